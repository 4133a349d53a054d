// faced receiver for Unity: applies faced's VMC stream to blend shapes and a head bone.
//
// Consumes VMC over OSC/UDP (faced's `vmc` sink, default 127.0.0.1:39539) through the
// plain-C# core (Faced.Vmc.VmcUdpReceiver: a worker thread fills a bounded queue).  On
// the main thread, Update() takes the newest frame and emits it onto the scene: each
// weight (0..1) goes to every SkinnedMeshRenderer blend shape with a matching name
// (Faced.Vmc.BlendShapeNames.Key: case-insensitive, _L/_R tolerant) scaled to Unity's
// 0..100, and the Head / LeftEye / RightEye rotations (already in Unity's frame) turn
// the assigned transforms from their rest rotation about the character root's axes.

using System.Collections.Generic;
using Faced.Vmc;
using UnityEngine;

namespace Faced
{
    [AddComponentMenu("faced/Faced Receiver")]
    [DisallowMultipleComponent]
    public sealed class FacedReceiver : MonoBehaviour
    {
        [Tooltip("UDP port faced's VMC sink sends to (VMC's Marionette port is 39539).")]
        public int port = VmcUdpReceiver.DefaultPort;

        [Tooltip("Address to listen on: 127.0.0.1 for this machine only, 0.0.0.0 for the network.")]
        public string bindAddress = "127.0.0.1";

        [Tooltip("Meshes whose blend shapes follow the face (face, teeth, tongue, eyelashes...).")]
        public SkinnedMeshRenderer[] faceMeshes = new SkinnedMeshRenderer[0];

        [Tooltip("The head bone; rotated by /VMC/Ext/Bone/Pos \"Head\" relative to its rest rotation.")]
        public Transform head;

        public Transform leftEye;
        public Transform rightEye;

        [Tooltip("The character's root: faced's rotations are about its axes (character facing +Z). Empty: the head's topmost parent.")]
        public Transform characterRoot;

        [Tooltip("Unity blend shape weight for a faced weight of 1 (Unity's usual range is 0..100).")]
        public float weightScale = 100f;

        [Tooltip("0 applies each frame as it is; towards 1 smooths more (exponential, per frame).")]
        [Range(0f, 0.95f)] public float smoothing = 0f;

        [Tooltip("Seconds without frames after which the face eases back to neutral (0: keep the last frame).")]
        public float neutralAfterSeconds = 2f;

        /// <summary>The newest frame applied, for scripts that want the raw weights.</summary>
        public VmcFrame LastFrame { get; private set; }
        /// <summary>Incoming names that match no blend shape on any face mesh.</summary>
        public IEnumerable<string> UnmatchedNames { get { return unmatched; } }
        public VmcUdpReceiver Receiver { get { return receiver; } }

        struct Target
        {
            public SkinnedMeshRenderer Mesh;
            public int Index;
        }

        VmcUdpReceiver receiver;
        readonly Dictionary<string, List<Target>> targetsByKey = new Dictionary<string, List<Target>>();
        readonly Dictionary<string, string> keyByName = new Dictionary<string, string>();
        readonly Dictionary<string, float> current = new Dictionary<string, float>();
        readonly HashSet<string> unmatched = new HashSet<string>();
        Quaternion headRest = Quaternion.identity, leftEyeRest = Quaternion.identity, rightEyeRest = Quaternion.identity;

        void OnEnable()
        {
            BuildTargets();
            if (head) headRest = head.localRotation;
            if (leftEye) leftEyeRest = leftEye.localRotation;
            if (rightEye) rightEyeRest = rightEye.localRotation;
            try
            {
                receiver = new VmcUdpReceiver(port, bindAddress);
            }
            catch (System.Exception err)
            {
                Debug.LogError("faced: cannot listen on " + bindAddress + ":" + port + ": " + err.Message, this);
                enabled = false;
            }
        }

        void OnDisable()
        {
            if (receiver != null)
            {
                receiver.Dispose();
                receiver = null;
            }
        }

        /// <summary>Rebuild the name table, e.g. after swapping meshes at run time.</summary>
        public void BuildTargets()
        {
            targetsByKey.Clear();
            keyByName.Clear();
            unmatched.Clear();
            current.Clear();
            foreach (var mesh in faceMeshes)
            {
                if (mesh == null || mesh.sharedMesh == null) continue;
                var shared = mesh.sharedMesh;
                for (int i = 0; i < shared.blendShapeCount; i++)
                {
                    string key = BlendShapeNames.Key(shared.GetBlendShapeName(i));
                    List<Target> list;
                    if (!targetsByKey.TryGetValue(key, out list))
                        targetsByKey[key] = list = new List<Target>();
                    list.Add(new Target { Mesh = mesh, Index = i });
                }
            }
        }

        void Update()
        {
            if (receiver == null) return;
            VmcFrame frame = receiver.TakeLatest();
            if (frame == null)
            {
                if (neutralAfterSeconds > 0f && LastFrame != null && receiver.Stale(neutralAfterSeconds))
                    EaseToNeutral();
                return;
            }
            LastFrame = frame;
            float keep = smoothing;
            foreach (var kv in frame.Weights)
            {
                string key;
                if (!keyByName.TryGetValue(kv.Key, out key))
                    keyByName[kv.Key] = key = BlendShapeNames.Key(kv.Key);
                List<Target> list;
                if (!targetsByKey.TryGetValue(key, out list))
                {
                    unmatched.Add(kv.Key);
                    continue;
                }
                float previous;
                float value = Mathf.Clamp01(kv.Value);
                if (keep > 0f && current.TryGetValue(key, out previous))
                    value = previous * keep + value * (1f - keep);
                current[key] = value;
                foreach (var t in list)
                    t.Mesh.SetBlendShapeWeight(t.Index, value * weightScale);
            }
            if (frame.HasHead && head) ApplyBone(head, headRest, frame.Head, keep);
            if (frame.HasLeftEye && leftEye) ApplyBone(leftEye, leftEyeRest, frame.LeftEye, keep);
            if (frame.HasRightEye && rightEye) ApplyBone(rightEye, rightEyeRest, frame.RightEye, keep);
        }

        void EaseToNeutral()
        {
            var keys = new List<string>(current.Keys);
            foreach (var key in keys)
            {
                float value = current[key] * 0.9f;
                current[key] = value;
                foreach (var t in targetsByKey[key])
                    t.Mesh.SetBlendShapeWeight(t.Index, value * weightScale);
            }
            if (head) head.localRotation = Quaternion.Slerp(head.localRotation, headRest, 0.1f);
        }

        // Turn a bone from its rest by faced's rotation about the character's axes, whatever
        // the bone's own orientation: world = (R q R^-1) * parent * rest, R the root's rotation.
        void ApplyBone(Transform bone, Quaternion rest, BonePose pose, float keep)
        {
            Transform rootTransform = characterRoot ? characterRoot : bone.root;
            Quaternion root = rootTransform ? rootTransform.rotation : Quaternion.identity;
            Quaternion parent = bone.parent ? bone.parent.rotation : Quaternion.identity;
            Quaternion turn = root * Rotation(pose) * Quaternion.Inverse(root);
            Quaternion target = Quaternion.Inverse(parent) * turn * parent * rest;
            bone.localRotation = Blend(bone.localRotation, target, keep);
        }

        static Quaternion Rotation(BonePose p)
        {
            // VMC poses are already in Unity's left-handed frame.
            return new Quaternion(p.Qx, p.Qy, p.Qz, p.Qw);
        }

        static Quaternion Blend(Quaternion from, Quaternion to, float keep)
        {
            return keep > 0f ? Quaternion.Slerp(to, from, keep) : to;
        }
    }
}
