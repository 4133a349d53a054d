// Test driver for the Unity package's plain-C# core (Runtime/Core), run under mono by
// tests/clients.  Not part of the package.
//
//   mono FacedCoreCli.exe receive PORT FRAMES TIMEOUT_S   listen, print frames as JSON lines
//   mono FacedCoreCli.exe decode FILE...                  decode OSC datagrams from files
//   mono FacedCoreCli.exe keys NAME...                    print blendshape name keys
//   mono FacedCoreCli.exe frame FILE...                   decode msgpack frame bodies
//   mono FacedCoreCli.exe bench FILE N                    time OSC parse + VMC assembly of a datagram
//
// Output is one JSON object per line.

using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.Globalization;
using System.IO;
using System.Text;
using System.Threading;
using Faced.Frames;
using Faced.Osc;
using Faced.Vmc;

static class FacedCoreCli
{
    static int Main(string[] args)
    {
        if (args.Length < 1) return Usage();
        try
        {
            switch (args[0])
            {
                case "receive":
                    if (args.Length != 4) return Usage();
                    return Receive(int.Parse(args[1]), int.Parse(args[2]), double.Parse(args[3], CultureInfo.InvariantCulture));
                case "decode":
                    return Decode(args);
                case "keys":
                    return Keys(args);
                case "frame":
                    return Frames(args);
                case "bench":
                    if (args.Length != 3) return Usage();
                    return Bench(args[1], int.Parse(args[2]));
                default:
                    return Usage();
            }
        }
        catch (Exception err)
        {
            Console.Error.WriteLine("error: " + err.GetType().Name + ": " + err.Message);
            return 2;
        }
    }

    static int Usage()
    {
        Console.Error.WriteLine("usage: FacedCoreCli receive PORT FRAMES TIMEOUT_S | decode FILE... | keys NAME...");
        return 64;
    }

    static int Receive(int port, int wanted, double timeout)
    {
        using (var receiver = new VmcUdpReceiver(port, "127.0.0.1", 64))
        {
            Console.WriteLine("{\"listening\":" + receiver.Port + "}");
            Console.Out.Flush();
            var watch = Stopwatch.StartNew();
            int got = 0;
            while (got < wanted && watch.Elapsed.TotalSeconds < timeout)
            {
                VmcFrame frame;
                if (!receiver.TryDequeue(out frame)) { Thread.Sleep(2); continue; }
                Console.WriteLine(FrameJson(frame));
                Console.Out.Flush();
                got++;
            }
            var sb = new StringBuilder("{\"done\":{");
            sb.Append("\"frames\":").Append(got);
            sb.Append(",\"packets\":").Append(receiver.Packets);
            sb.Append(",\"dropped\":").Append(receiver.Dropped);
            sb.Append(",\"errors\":").Append(receiver.Errors);
            sb.Append(",\"rejected\":").Append(receiver.Rejected);
            sb.Append(",\"last_error\":").Append(Str(receiver.LastError));
            sb.Append("}}");
            Console.WriteLine(sb.ToString());
            return got >= wanted ? 0 : 3;
        }
    }

    static int Decode(string[] args)
    {
        for (int i = 1; i < args.Length; i++)
        {
            byte[] data = File.ReadAllBytes(args[i]);
            var sb = new StringBuilder("{\"file\":").Append(Str(args[i]));
            try
            {
                var messages = OscParser.Parse(data, data.Length);
                sb.Append(",\"messages\":[");
                for (int k = 0; k < messages.Count; k++)
                {
                    if (k > 0) sb.Append(',');
                    var m = messages[k];
                    sb.Append("{\"address\":").Append(Str(m.Address)).Append(",\"tags\":").Append(Str(m.TypeTags)).Append(",\"args\":[");
                    for (int a = 0; a < m.Args.Length; a++)
                    {
                        if (a > 0) sb.Append(',');
                        sb.Append(Value(m.Args[a]));
                    }
                    sb.Append("]}");
                }
                sb.Append(']');
                var frame = new VmcFrameAssembler().Feed(messages);
                sb.Append(",\"frame\":").Append(frame == null ? "null" : FrameJson(frame));
            }
            catch (OscFormatException err)
            {
                sb.Append(",\"error\":").Append(Str(err.Message));
            }
            sb.Append('}');
            Console.WriteLine(sb.ToString());
        }
        return 0;
    }

    static int Bench(string path, int n)
    {
        byte[] data = File.ReadAllBytes(path);
        var assembler = new VmcFrameAssembler();
        for (int i = 0; i < 2000; i++) assembler.Feed(OscParser.Parse(data, data.Length)); // JIT warm-up
        var samples = new double[n];
        var watch = new Stopwatch();
        for (int i = 0; i < n; i++)
        {
            watch.Restart();
            var frame = assembler.Feed(OscParser.Parse(data, data.Length));
            watch.Stop();
            if (frame == null) throw new InvalidOperationException("no frame from " + path);
            samples[i] = watch.Elapsed.TotalMilliseconds * 1000.0;
        }
        Array.Sort(samples);
        Console.WriteLine("{\"bytes\":" + data.Length + ",\"n\":" + n + ",\"median_us\":" + Num(samples[n / 2])
                          + ",\"p99_us\":" + Num(samples[Math.Min(n - 1, (int)(n * 0.99))]) + "}");
        return 0;
    }

    static int Keys(string[] args)
    {
        var sb = new StringBuilder("{");
        for (int i = 1; i < args.Length; i++)
        {
            if (i > 1) sb.Append(',');
            sb.Append(Str(args[i])).Append(':').Append(Str(BlendShapeNames.Key(args[i])));
        }
        Console.WriteLine(sb.Append('}').ToString());
        return 0;
    }

    static int Frames(string[] args)
    {
        for (int i = 1; i < args.Length; i++)
        {
            var sb = new StringBuilder("{\"file\":").Append(Str(args[i]));
            try
            {
                var f = FrameDecoder.Decode(File.ReadAllBytes(args[i]));
                sb.Append(",\"v\":").Append(f.Version).Append(",\"seq\":").Append(f.Sequence);
                sb.Append(",\"t\":").Append(Num(f.Time)).Append(",\"weights\":{");
                bool first = true;
                foreach (var kv in f.Weights)
                {
                    if (!first) sb.Append(',');
                    first = false;
                    sb.Append(Str(kv.Key)).Append(':').Append(Num(kv.Value));
                }
                sb.Append("},\"head\":{\"yaw\":").Append(Num(f.HeadYaw)).Append(",\"pitch\":").Append(Num(f.HeadPitch));
                sb.Append(",\"roll\":").Append(Num(f.HeadRoll)).Append(",\"quat\":[");
                for (int k = 0; k < 4; k++) sb.Append(k > 0 ? "," : "").Append(Num(f.HeadQuat[k]));
                sb.Append("]},\"gaze\":");
                if (f.HasGaze)
                    sb.Append("{\"left\":{\"yaw\":").Append(Num(f.LeftYaw)).Append(",\"pitch\":").Append(Num(f.LeftPitch))
                      .Append("},\"right\":{\"yaw\":").Append(Num(f.RightYaw)).Append(",\"pitch\":").Append(Num(f.RightPitch)).Append("}}");
                else
                    sb.Append("null");
                sb.Append(",\"regions\":{");
                first = true;
                foreach (var kv in f.Drivers)
                {
                    if (!first) sb.Append(',');
                    first = false;
                    sb.Append(Str(kv.Key)).Append(':').Append(kv.Value == null ? "null" : Str(kv.Value));
                }
                sb.Append('}');
            }
            catch (FrameFormatException err)
            {
                sb.Append(",\"error\":").Append(Str(err.Message));
            }
            Console.WriteLine(sb.Append('}').ToString());
        }
        return 0;
    }

    static string FrameJson(VmcFrame f)
    {
        var sb = new StringBuilder("{\"seq\":").Append(f.Sequence);
        sb.Append(",\"t\":").Append(Num(f.Time));
        sb.Append(",\"loaded\":").Append(f.Loaded);
        sb.Append(",\"weights\":{");
        bool first = true;
        foreach (var kv in f.Weights)
        {
            if (!first) sb.Append(',');
            first = false;
            sb.Append(Str(kv.Key)).Append(':').Append(Num(kv.Value));
        }
        sb.Append('}');
        sb.Append(",\"head\":").Append(f.HasHead ? Pose(f.Head) : "null");
        sb.Append(",\"left_eye\":").Append(f.HasLeftEye ? Pose(f.LeftEye) : "null");
        sb.Append(",\"right_eye\":").Append(f.HasRightEye ? Pose(f.RightEye) : "null");
        return sb.Append('}').ToString();
    }

    static string Pose(BonePose p)
    {
        return "[" + Num(p.Px) + "," + Num(p.Py) + "," + Num(p.Pz) + "," + Num(p.Qx) + "," + Num(p.Qy) + "," + Num(p.Qz) + "," + Num(p.Qw) + "]";
    }

    static string Value(object v)
    {
        if (v == null) return "null";
        if (v is bool) return (bool)v ? "true" : "false";
        if (v is float) return Num((float)v);
        if (v is double) return Num((double)v);
        if (v is int || v is long || v is uint || v is ulong) return Convert.ToString(v, CultureInfo.InvariantCulture);
        if (v is char) return ((int)(char)v).ToString(CultureInfo.InvariantCulture);
        if (v is string) return Str((string)v);
        var bytes = v as byte[];
        if (bytes != null) return Str(Convert.ToBase64String(bytes));
        return Str(v.ToString());
    }

    static string Num(float x)
    {
        if (float.IsNaN(x) || float.IsInfinity(x)) return "null";
        return x.ToString("R", CultureInfo.InvariantCulture);
    }

    static string Num(double x)
    {
        if (double.IsNaN(x) || double.IsInfinity(x)) return "null";
        return x.ToString("G17", CultureInfo.InvariantCulture); // "R" does not always round-trip doubles
    }

    static string Str(string s)
    {
        var sb = new StringBuilder("\"");
        foreach (char c in s ?? "")
        {
            switch (c)
            {
                case '"': sb.Append("\\\""); break;
                case '\\': sb.Append("\\\\"); break;
                case '\n': sb.Append("\\n"); break;
                case '\r': sb.Append("\\r"); break;
                case '\t': sb.Append("\\t"); break;
                default:
                    if (c < 0x20) sb.Append("\\u").Append(((int)c).ToString("x4"));
                    else sb.Append(c);
                    break;
            }
        }
        return sb.Append('"').ToString();
    }
}
