// faced's ZeroMQ frame maps (topic "frame", msgpack): plain C#, no UnityEngine.
//
// Consumes the msgpack body of one ZeroMQ message (protocol/README.md, "Topic frame")
// and emits a FacedFrame: protocol version, sequence number, publish time, the 52 ARKit
// weights, head yaw/pitch/roll and quaternion (glTF frame), gaze when present, and the
// source that drove each region.  For projects that subscribe with a ZeroMQ library
// (e.g. NetMQ); the VMC path (VmcUdpReceiver) needs none.  Unknown keys are ignored, as
// the protocol asks; a frame whose version is newer than this decoder's is rejected.

using System;
using System.Collections.Generic;
using System.Text;

namespace Faced.Frames
{
    /// <summary>A body that is not a valid faced frame; the message says what and where.</summary>
    public sealed class FrameFormatException : Exception
    {
        public FrameFormatException(string message) : base(message) { }
    }

    /// <summary>One decoded frame.  Angles in degrees; quaternion (x, y, z, w) in the glTF frame.</summary>
    public sealed class FacedFrame
    {
        public int Version;
        public long Sequence;
        /// <summary>Unix seconds at publish.</summary>
        public double Time;
        public readonly Dictionary<string, double> Weights = new Dictionary<string, double>();
        public double HeadYaw, HeadPitch, HeadRoll;
        public double[] HeadQuat = { 0, 0, 0, 1 };
        public bool HasGaze;
        public double LeftYaw, LeftPitch, RightYaw, RightPitch;
        /// <summary>Region -> name of the source that drove it (null when none did).</summary>
        public readonly Dictionary<string, string> Drivers = new Dictionary<string, string>();
    }

    /// <summary>Decodes msgpack bodies of faced's "frame" topic.</summary>
    public static class FrameDecoder
    {
        /// <summary>The newest protocol version this decoder understands (faced/_version.py).</summary>
        public const int SupportedVersion = 1;

        public static FacedFrame Decode(byte[] body)
        {
            if (body == null) throw new ArgumentNullException("body");
            var reader = new MsgPackReader(body);
            object root = reader.Read();
            if (reader.Position != body.Length)
                throw new FrameFormatException((body.Length - reader.Position) + " trailing bytes after the frame map");
            var map = root as Dictionary<string, object>;
            if (map == null) throw new FrameFormatException("frame body is " + Describe(root) + ", expected a map");
            var f = new FacedFrame();
            f.Version = (int)Integer(map, "v");
            if (f.Version > SupportedVersion)
                throw new FrameFormatException("frame protocol version " + f.Version + " is newer than this decoder's " + SupportedVersion + ": update the faced receiver");
            f.Sequence = Integer(map, "seq");
            f.Time = Number(map, "t", "t");
            foreach (var kv in Map(map, "weights", "weights"))
                f.Weights[kv.Key] = ToDouble(kv.Value, "weights." + kv.Key);
            var head = Map(map, "head", "head");
            f.HeadYaw = Number(head, "yaw", "head.yaw");
            f.HeadPitch = Number(head, "pitch", "head.pitch");
            f.HeadRoll = Number(head, "roll", "head.roll");
            object quat;
            if (head.TryGetValue("quat", out quat))
            {
                var list = quat as List<object>;
                if (list == null || list.Count != 4) throw new FrameFormatException("head.quat is " + Describe(quat) + ", expected a list of 4 numbers");
                for (int i = 0; i < 4; i++) f.HeadQuat[i] = ToDouble(list[i], "head.quat[" + i + "]");
            }
            object gaze;
            if (map.TryGetValue("gaze", out gaze) && gaze != null)
            {
                var g = gaze as Dictionary<string, object>;
                if (g == null) throw new FrameFormatException("gaze is " + Describe(gaze) + ", expected a map");
                var left = Map(g, "left", "gaze.left");
                var right = Map(g, "right", "gaze.right");
                f.HasGaze = true;
                f.LeftYaw = Number(left, "yaw", "gaze.left.yaw");
                f.LeftPitch = Number(left, "pitch", "gaze.left.pitch");
                f.RightYaw = Number(right, "yaw", "gaze.right.yaw");
                f.RightPitch = Number(right, "pitch", "gaze.right.pitch");
            }
            object sources;
            if (map.TryGetValue("sources", out sources))
            {
                var s = sources as Dictionary<string, object>;
                object regions;
                if (s != null && s.TryGetValue("regions", out regions) && regions is Dictionary<string, object>)
                    foreach (var kv in (Dictionary<string, object>)regions)
                        f.Drivers[kv.Key] = kv.Value as string;
            }
            return f;
        }

        static Dictionary<string, object> Map(Dictionary<string, object> m, string key, string path)
        {
            object v;
            if (!m.TryGetValue(key, out v)) throw new FrameFormatException(path + " is missing");
            var d = v as Dictionary<string, object>;
            if (d == null) throw new FrameFormatException(path + " is " + Describe(v) + ", expected a map");
            return d;
        }

        static double Number(Dictionary<string, object> m, string key, string path)
        {
            object v;
            if (!m.TryGetValue(key, out v)) throw new FrameFormatException(path + " is missing");
            return ToDouble(v, path);
        }

        static long Integer(Dictionary<string, object> m, string key)
        {
            object v;
            if (!m.TryGetValue(key, out v)) throw new FrameFormatException(key + " is missing");
            if (v is long) return (long)v;
            if (v is ulong && (ulong)v <= long.MaxValue) return (long)(ulong)v;
            throw new FrameFormatException(key + " is " + Describe(v) + ", expected an integer");
        }

        static double ToDouble(object v, string path)
        {
            if (v is double) return (double)v;
            if (v is float) return (float)v;
            if (v is long) return (long)v;
            if (v is ulong) return (ulong)v;
            throw new FrameFormatException(path + " is " + Describe(v) + ", expected a number");
        }

        internal static string Describe(object v)
        {
            if (v == null) return "nil";
            if (v is string) return "the string \"" + v + "\"";
            if (v is Dictionary<string, object>) return "a map";
            if (v is List<object>) return "a list of " + ((List<object>)v).Count;
            if (v is byte[]) return "binary data";
            return "the " + v.GetType().Name + " " + v;
        }
    }

    /// <summary>A small msgpack reader: maps (string keys) become Dictionary, arrays List,
    /// integers long (ulong above long.MaxValue), floats double or float, str string,
    /// bin byte[].  Extension types are rejected.</summary>
    public sealed class MsgPackReader
    {
        /// <summary>Containers nested deeper than this are rejected.</summary>
        public const int MaxDepth = 32;

        readonly byte[] data;
        int pos;

        public MsgPackReader(byte[] data)
        {
            this.data = data;
        }

        public int Position { get { return pos; } }

        public object Read()
        {
            return Read(0);
        }

        object Read(int depth)
        {
            if (depth > MaxDepth) throw new FrameFormatException("msgpack nested deeper than " + MaxDepth + " at byte " + pos);
            int at = pos;
            byte b = U8();
            if (b <= 0x7f) return (long)b;
            if (b >= 0xe0) return (long)(sbyte)b;
            if ((b & 0xf0) == 0x80) return ReadMap(b & 0x0f, depth);
            if ((b & 0xf0) == 0x90) return ReadArray(b & 0x0f, depth);
            if ((b & 0xe0) == 0xa0) return Str(b & 0x1f);
            switch (b)
            {
                case 0xc0: return null;
                case 0xc2: return false;
                case 0xc3: return true;
                case 0xc4: return Bin(U8());
                case 0xc5: return Bin(U16());
                case 0xc6: return Bin(Length(U32()));
                case 0xca: { var fb = new FloatUnion { U = (uint)U32() }; return fb.F; }
                case 0xcb: { var db = new DoubleUnion { U = U64() }; return db.D; }
                case 0xcc: return (long)U8();
                case 0xcd: return (long)U16();
                case 0xce: return (long)U32();
                case 0xcf: { ulong u = U64(); return u <= long.MaxValue ? (object)(long)u : u; }
                case 0xd0: return (long)(sbyte)U8();
                case 0xd1: return (long)(short)U16();
                case 0xd2: return (long)(int)U32();
                case 0xd3: return (long)U64();
                case 0xd9: return Str(U8());
                case 0xda: return Str(U16());
                case 0xdb: return Str(Length(U32()));
                case 0xdc: return ReadArray(U16(), depth);
                case 0xdd: return ReadArray(Length(U32()), depth);
                case 0xde: return ReadMap(U16(), depth);
                case 0xdf: return ReadMap(Length(U32()), depth);
            }
            throw new FrameFormatException("msgpack type byte 0x" + b.ToString("x2") + " at byte " + at + " is not supported (extension types are not used by faced)");
        }

        Dictionary<string, object> ReadMap(int n, int depth)
        {
            var m = new Dictionary<string, object>(n);
            for (int i = 0; i < n; i++)
            {
                int at = pos;
                var key = Read(depth + 1) as string;
                if (key == null) throw new FrameFormatException("map key at byte " + at + " is not a string");
                m[key] = Read(depth + 1);
            }
            return m;
        }

        List<object> ReadArray(int n, int depth)
        {
            var list = new List<object>(Math.Min(n, 1024));
            for (int i = 0; i < n; i++) list.Add(Read(depth + 1));
            return list;
        }

        int Length(long n)
        {
            if (n > data.Length - pos) throw new FrameFormatException("truncated msgpack: length " + n + " at byte " + pos + " exceeds the " + (data.Length - pos) + " bytes left");
            return (int)n;
        }

        void Need(int n)
        {
            if (data.Length - pos < n) throw new FrameFormatException("truncated msgpack: need " + n + " bytes at byte " + pos + ", " + (data.Length - pos) + " left");
        }

        byte U8() { Need(1); return data[pos++]; }
        int U16() { Need(2); int v = (data[pos] << 8) | data[pos + 1]; pos += 2; return v; }
        long U32() { Need(4); long v = ((long)data[pos] << 24) | ((long)data[pos + 1] << 16) | ((long)data[pos + 2] << 8) | data[pos + 3]; pos += 4; return v; }
        ulong U64() { ulong hi = (ulong)U32(); ulong lo = (ulong)U32(); return (hi << 32) | lo; }

        string Str(int n)
        {
            Length(n);
            string s = Encoding.UTF8.GetString(data, pos, n);
            pos += n;
            return s;
        }

        byte[] Bin(int n)
        {
            Length(n);
            var b = new byte[n];
            Buffer.BlockCopy(data, pos, b, 0, n);
            pos += n;
            return b;
        }

        [System.Runtime.InteropServices.StructLayout(System.Runtime.InteropServices.LayoutKind.Explicit)]
        struct FloatUnion
        {
            [System.Runtime.InteropServices.FieldOffset(0)] public uint U;
            [System.Runtime.InteropServices.FieldOffset(0)] public float F;
        }

        [System.Runtime.InteropServices.StructLayout(System.Runtime.InteropServices.LayoutKind.Explicit)]
        struct DoubleUnion
        {
            [System.Runtime.InteropServices.FieldOffset(0)] public ulong U;
            [System.Runtime.InteropServices.FieldOffset(0)] public double D;
        }
    }
}
