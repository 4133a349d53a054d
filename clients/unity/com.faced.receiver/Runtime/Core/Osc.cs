// OSC 1.0 packet decoding: plain C#, no UnityEngine, no allocation-heavy helpers.
//
// Consumes one UDP datagram (an OSC message or a bundle, bundles may nest) and emits the
// messages it holds, in order.  Wire rules: strings are NUL-terminated and padded to a
// multiple of 4 bytes; int32, float32, int64, float64 are big-endian; a bundle is
// "#bundle\0" + an 8-byte timetag + elements, each prefixed by its int32 size.

using System;
using System.Collections.Generic;
using System.Runtime.InteropServices;
using System.Text;

namespace Faced.Osc
{
    /// <summary>A datagram that is not valid OSC; the message says what and where.</summary>
    public sealed class OscFormatException : Exception
    {
        public OscFormatException(string message) : base(message) { }
    }

    /// <summary>One decoded OSC message: address, type tags (without the comma), arguments.</summary>
    /// <remarks>Argument types: 'i' int, 'f' float, 's'/'S' string, 'b' byte[], 'h' long,
    /// 'd' double, 't' ulong (timetag), 'c' char, 'r'/'m' uint, 'T'/'F' bool, 'N' null,
    /// 'I' "impulse" (the string "impulse").</remarks>
    public sealed class OscMessage
    {
        public readonly string Address;
        public readonly string TypeTags;
        public readonly object[] Args;

        public OscMessage(string address, string typeTags, object[] args)
        {
            Address = address;
            TypeTags = typeTags;
            Args = args;
        }
    }

    [StructLayout(LayoutKind.Explicit)]
    struct FloatBits
    {
        [FieldOffset(0)] public int Int;
        [FieldOffset(0)] public float Float;
    }

    [StructLayout(LayoutKind.Explicit)]
    struct DoubleBits
    {
        [FieldOffset(0)] public long Long;
        [FieldOffset(0)] public double Double;
    }

    /// <summary>Decodes OSC datagrams into <see cref="OscMessage"/> lists.</summary>
    public static class OscParser
    {
        /// <summary>Bundles nested deeper than this are rejected.</summary>
        public const int MaxDepth = 8;

        static readonly byte[] BundleTag = Encoding.ASCII.GetBytes("#bundle\0");

        /// <summary>Decode a whole datagram; throws <see cref="OscFormatException"/>.</summary>
        public static List<OscMessage> Parse(byte[] data, int length)
        {
            var output = new List<OscMessage>();
            Parse(data, 0, length, output);
            return output;
        }

        /// <summary>Decode <paramref name="length"/> bytes at <paramref name="offset"/> into <paramref name="output"/>.</summary>
        public static void Parse(byte[] data, int offset, int length, List<OscMessage> output)
        {
            if (data == null) throw new ArgumentNullException("data");
            if (offset < 0 || length < 0 || offset + length > data.Length)
                throw new OscFormatException("packet range " + offset + "+" + length + " is outside the " + data.Length + "-byte buffer");
            ParseElement(data, offset, offset + length, output, 0);
        }

        static void ParseElement(byte[] d, int start, int end, List<OscMessage> output, int depth)
        {
            if (end - start < 4)
                throw new OscFormatException("OSC element of " + (end - start) + " bytes at offset " + start + " is too short (minimum 4)");
            if (d[start] == (byte)'/')
                output.Add(ParseMessage(d, start, end));
            else if (d[start] == (byte)'#')
                ParseBundle(d, start, end, output, depth);
            else
                throw new OscFormatException("byte 0x" + d[start].ToString("x2") + " at offset " + start + " starts neither a message ('/') nor a bundle ('#bundle')");
        }

        static void ParseBundle(byte[] d, int start, int end, List<OscMessage> output, int depth)
        {
            if (depth >= MaxDepth)
                throw new OscFormatException("bundles nested deeper than " + MaxDepth + " at offset " + start);
            if (end - start < 16)
                throw new OscFormatException("bundle of " + (end - start) + " bytes at offset " + start + " is shorter than its 16-byte header");
            for (int k = 0; k < BundleTag.Length; k++)
                if (d[start + k] != BundleTag[k])
                    throw new OscFormatException("element at offset " + start + " starts with '#' but is not '#bundle'");
            int pos = start + 16; // tag + timetag (ignored: faced sends "immediately")
            while (pos < end)
            {
                if (end - pos < 4)
                    throw new OscFormatException("truncated bundle element size at offset " + pos);
                int size = ReadInt32(d, pos);
                pos += 4;
                if (size <= 0 || size % 4 != 0 || size > end - pos)
                    throw new OscFormatException("bundle element size " + size + " at offset " + (pos - 4) + " is invalid (" + (end - pos) + " bytes left, sizes are positive multiples of 4)");
                ParseElement(d, pos, pos + size, output, depth + 1);
                pos += size;
            }
        }

        static OscMessage ParseMessage(byte[] d, int start, int end)
        {
            int pos = start;
            string address = ReadString(d, ref pos, start, end, "address");
            if (pos >= end)
                return new OscMessage(address, "", new object[0]); // OSC 1.0 allows a missing type tag string
            if (d[pos] != (byte)',')
                throw new OscFormatException("message " + address + ": type tag string at offset " + pos + " does not start with ','");
            string tags = ReadString(d, ref pos, start, end, "type tags").Substring(1);
            var args = new object[tags.Length];
            for (int k = 0; k < tags.Length; k++)
            {
                char tag = tags[k];
                switch (tag)
                {
                    case 'i': Need(d, pos, 4, end, address, tag); args[k] = ReadInt32(d, pos); pos += 4; break;
                    case 'f': Need(d, pos, 4, end, address, tag); args[k] = ReadFloat(d, pos); pos += 4; break;
                    case 'c': Need(d, pos, 4, end, address, tag); args[k] = (char)ReadInt32(d, pos); pos += 4; break;
                    case 'r':
                    case 'm': Need(d, pos, 4, end, address, tag); args[k] = (uint)ReadInt32(d, pos); pos += 4; break;
                    case 'h': Need(d, pos, 8, end, address, tag); args[k] = ReadInt64(d, pos); pos += 8; break;
                    case 't': Need(d, pos, 8, end, address, tag); args[k] = (ulong)ReadInt64(d, pos); pos += 8; break;
                    case 'd':
                        Need(d, pos, 8, end, address, tag);
                        var db = new DoubleBits { Long = ReadInt64(d, pos) };
                        args[k] = db.Double; pos += 8; break;
                    case 's':
                    case 'S': args[k] = ReadString(d, ref pos, start, end, "string argument " + k); break;
                    case 'b':
                        Need(d, pos, 4, end, address, tag);
                        int n = ReadInt32(d, pos);
                        pos += 4;
                        if (n < 0 || n > end - pos)
                            throw new OscFormatException("message " + address + ": blob size " + n + " at offset " + (pos - 4) + " exceeds the " + (end - pos) + " bytes left");
                        var blob = new byte[n];
                        Buffer.BlockCopy(d, pos, blob, 0, n);
                        pos += (n + 3) & ~3;
                        args[k] = blob; break;
                    case 'T': args[k] = true; break;
                    case 'F': args[k] = false; break;
                    case 'N': args[k] = null; break;
                    case 'I': args[k] = "impulse"; break;
                    default:
                        throw new OscFormatException("message " + address + ": unsupported type tag '" + tag + "' (supported: i f s S b h d t c r m T F N I)");
                }
            }
            if (pos > end)
                throw new OscFormatException("message " + address + ": arguments run " + (pos - end) + " bytes past the end");
            return new OscMessage(address, tags, args);
        }

        static void Need(byte[] d, int pos, int n, int end, string address, char tag)
        {
            if (end - pos < n)
                throw new OscFormatException("message " + address + ": argument '" + tag + "' at offset " + pos + " needs " + n + " bytes, " + (end - pos) + " left");
        }

        static string ReadString(byte[] d, ref int pos, int start, int end, string what)
        {
            int zero = Array.IndexOf(d, (byte)0, pos, end - pos);
            if (zero < 0)
                throw new OscFormatException(what + " at offset " + pos + " has no NUL terminator before the end of the element");
            string s = Encoding.UTF8.GetString(d, pos, zero - pos);
            pos = start + ((zero - start + 4) & ~3); // padding is relative to the element start
            if (pos > end)
                throw new OscFormatException(what + " at offset " + zero + " is missing its padding");
            return s;
        }

        /// <summary>Big-endian int32 at <paramref name="pos"/>.</summary>
        public static int ReadInt32(byte[] d, int pos)
        {
            return (d[pos] << 24) | (d[pos + 1] << 16) | (d[pos + 2] << 8) | d[pos + 3];
        }

        /// <summary>Big-endian float32 at <paramref name="pos"/>.</summary>
        public static float ReadFloat(byte[] d, int pos)
        {
            var fb = new FloatBits { Int = ReadInt32(d, pos) };
            return fb.Float;
        }

        static long ReadInt64(byte[] d, int pos)
        {
            return ((long)(uint)ReadInt32(d, pos) << 32) | (uint)ReadInt32(d, pos + 4);
        }
    }
}
