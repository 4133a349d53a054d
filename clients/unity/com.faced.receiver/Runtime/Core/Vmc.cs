// VMC (Virtual Motion Capture protocol) meaning: OSC messages -> face frames.
// Plain C#, no UnityEngine.
//
// Consumes the messages of one datagram at a time (OscParser output) and emits a VmcFrame
// when the datagram committed something: /VMC/Ext/Blend/Val values become visible at
// /VMC/Ext/Blend/Apply; /VMC/Ext/Bone/Pos for Head, LeftEye and RightEye update at once;
// /VMC/Ext/T and /VMC/Ext/OK are kept.  Messages with wrong argument types are rejected
// and counted (as EVMC4U does); unknown addresses are ignored.

using System;
using System.Collections.Generic;
using Faced.Osc;

namespace Faced.Vmc
{
    /// <summary>A bone pose in Unity's left-handed frame, as VMC sends it.</summary>
    public struct BonePose
    {
        public float Px, Py, Pz, Qx, Qy, Qz, Qw;

        public BonePose(float px, float py, float pz, float qx, float qy, float qz, float qw)
        {
            Px = px; Py = py; Pz = pz; Qx = qx; Qy = qy; Qz = qz; Qw = qw;
        }
    }

    /// <summary>One applied face state: blendshape weights (0..1, keyed by the sender's
    /// names), head and eye poses, the sender's time.</summary>
    public sealed class VmcFrame
    {
        /// <summary>Weights by the name the sender used (case preserved).</summary>
        public readonly Dictionary<string, float> Weights;
        public readonly bool HasHead, HasLeftEye, HasRightEye;
        public readonly BonePose Head, LeftEye, RightEye;
        /// <summary>/VMC/Ext/T (seconds), NaN if the sender has not sent one.</summary>
        public readonly float Time;
        /// <summary>/VMC/Ext/OK loaded flag (1 when the sender has a model), -1 if never sent.</summary>
        public readonly int Loaded;
        /// <summary>Counts frames from 1 in the order they were assembled.</summary>
        public readonly long Sequence;

        public VmcFrame(Dictionary<string, float> weights, bool hasHead, BonePose head,
                        bool hasLeftEye, BonePose leftEye, bool hasRightEye, BonePose rightEye,
                        float time, int loaded, long sequence)
        {
            Weights = weights;
            HasHead = hasHead; Head = head;
            HasLeftEye = hasLeftEye; LeftEye = leftEye;
            HasRightEye = hasRightEye; RightEye = rightEye;
            Time = time; Loaded = loaded; Sequence = sequence;
        }
    }

    /// <summary>Turns the messages of each datagram into <see cref="VmcFrame"/>s.  Not thread-safe:
    /// one assembler per receiving thread.</summary>
    public sealed class VmcFrameAssembler
    {
        public const string BlendVal = "/VMC/Ext/Blend/Val";
        public const string BlendApply = "/VMC/Ext/Blend/Apply";
        public const string BonePos = "/VMC/Ext/Bone/Pos";
        public const string Time = "/VMC/Ext/T";
        public const string Ok = "/VMC/Ext/OK";

        readonly Dictionary<string, float> pending = new Dictionary<string, float>();
        readonly Dictionary<string, float> applied = new Dictionary<string, float>();
        bool hasHead, hasLeftEye, hasRightEye;
        BonePose head, leftEye, rightEye;
        float time = float.NaN;
        int loaded = -1;
        long sequence;

        /// <summary>Messages rejected for wrong argument types.</summary>
        public long Rejected { get; private set; }
        /// <summary>Messages with addresses this receiver does not use (ignored).</summary>
        public long Ignored { get; private set; }
        /// <summary>The last rejection, for status displays.</summary>
        public string LastRejection { get; private set; }

        /// <summary>Feed one datagram's messages; returns the new frame, or null when the
        /// datagram committed nothing (no Apply and no bone).</summary>
        public VmcFrame Feed(List<OscMessage> messages)
        {
            bool changed = false;
            foreach (var m in messages)
            {
                switch (m.Address)
                {
                    case BlendVal:
                        if (m.TypeTags == "sf") pending[(string)m.Args[0]] = (float)m.Args[1];
                        else Reject(m, "(s name, f value)");
                        break;
                    case BlendApply:
                        foreach (var kv in pending) applied[kv.Key] = kv.Value;
                        pending.Clear();
                        changed = true;
                        break;
                    case BonePos:
                        if (m.TypeTags != "sfffffff") { Reject(m, "(s bone, f px py pz qx qy qz qw)"); break; }
                        var pose = new BonePose((float)m.Args[1], (float)m.Args[2], (float)m.Args[3],
                                                (float)m.Args[4], (float)m.Args[5], (float)m.Args[6], (float)m.Args[7]);
                        switch ((string)m.Args[0])
                        {
                            case "Head": head = pose; hasHead = true; changed = true; break;
                            case "LeftEye": leftEye = pose; hasLeftEye = true; changed = true; break;
                            case "RightEye": rightEye = pose; hasRightEye = true; changed = true; break;
                            default: Ignored++; break;
                        }
                        break;
                    case Time:
                        if (m.TypeTags == "f") time = (float)m.Args[0];
                        else Reject(m, "(f seconds)");
                        break;
                    case Ok:
                        if (m.TypeTags.Length >= 1 && m.TypeTags[0] == 'i') loaded = (int)m.Args[0];
                        else Reject(m, "(i loaded, ...)");
                        break;
                    default:
                        Ignored++;
                        break;
                }
            }
            if (!changed) return null;
            sequence++;
            return new VmcFrame(new Dictionary<string, float>(applied), hasHead, head, hasLeftEye, leftEye,
                                hasRightEye, rightEye, time, loaded, sequence);
        }

        void Reject(OscMessage m, string expected)
        {
            Rejected++;
            LastRejection = m.Address + " with type tags '" + m.TypeTags + "': expected " + expected;
        }
    }

    /// <summary>Blendshape name matching shared by every faced client.</summary>
    /// <remarks>Key(name): drop a "prefix." namespace (e.g. "blendShape1.jawOpen",
    /// "Facial_Blends.Blink_Left"), map a side suffix written with a separator
    /// ("_L", ".R", "-l", " Left", "_right") to "left"/"right", remove the separators
    /// '_', '.', '-', ' ', and lower-case.  So eyeBlinkLeft, EyeBlinkLeft, eyeBlink_L and
    /// EYEBLINK_LEFT share the key "eyeblinkleft".</remarks>
    public static class BlendShapeNames
    {
        public static string Key(string name)
        {
            if (string.IsNullOrEmpty(name)) return "";
            string s = name.Trim();
            int dot = s.LastIndexOf('.');
            if (dot >= 0 && dot < s.Length - 1)
            {
                string tail = s.Substring(dot + 1);
                if (!IsSide(tail)) s = tail;
            }
            string side = "";
            int sep = LastSeparator(s);
            if (sep > 0)
            {
                string tail = s.Substring(sep + 1);
                if (IsSide(tail))
                {
                    side = char.ToLowerInvariant(tail[0]) == 'l' ? "left" : "right";
                    s = s.Substring(0, sep);
                }
            }
            var sb = new System.Text.StringBuilder(s.Length + side.Length);
            foreach (char c in s)
                if (c != '_' && c != '.' && c != '-' && c != ' ') sb.Append(char.ToLowerInvariant(c));
            sb.Append(side);
            return sb.ToString();
        }

        static bool IsSide(string t)
        {
            string l = t.ToLowerInvariant();
            return l == "l" || l == "r" || l == "left" || l == "right";
        }

        static int LastSeparator(string s)
        {
            for (int i = s.Length - 1; i >= 0; i--)
                if (s[i] == '_' || s[i] == '.' || s[i] == '-' || s[i] == ' ') return i;
            return -1;
        }
    }
}
