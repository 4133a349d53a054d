// A UDP listener for faced's VMC stream: plain C#, no UnityEngine.
//
// A worker thread receives datagrams, decodes them (OscParser + VmcFrameAssembler) and
// pushes frames into a bounded queue that drops the oldest frame when full.  The game
// thread drains it (TakeLatest / TryDequeue) - in Unity from Update().  UDP has no
// connection, so a daemon that restarts is picked up again by itself; Stale tells a
// display when nothing arrived for a while.

using System;
using System.Collections.Generic;
using System.Diagnostics;
using System.Net;
using System.Net.Sockets;
using System.Threading;
using Faced.Osc;

namespace Faced.Vmc
{
    public sealed class VmcUdpReceiver : IDisposable
    {
        /// <summary>The VMC Marionette port (protocol.vmc.info).</summary>
        public const int DefaultPort = 39539;

        readonly Socket socket;
        readonly Thread thread;
        readonly object gate = new object();
        readonly Queue<VmcFrame> queue;
        readonly int capacity;
        readonly Stopwatch clock = Stopwatch.StartNew();
        volatile bool stopping;
        long packets, frames, dropped, errors, lastFrameMs = -1;
        string lastError = "";
        readonly VmcFrameAssembler assembler = new VmcFrameAssembler();

        /// <summary>Bind <paramref name="bindAddress"/>:<paramref name="port"/> (port 0 picks a free
        /// one, see <see cref="Port"/>) and start the worker thread.  Throws SocketException when
        /// the port is taken.</summary>
        public VmcUdpReceiver(int port = DefaultPort, string bindAddress = "127.0.0.1", int queueCapacity = 4)
        {
            if (port < 0 || port > 65535) throw new ArgumentOutOfRangeException("port", port, "port must be in 0..65535");
            if (queueCapacity < 1) throw new ArgumentOutOfRangeException("queueCapacity", queueCapacity, "queue capacity must be >= 1");
            capacity = queueCapacity;
            queue = new Queue<VmcFrame>(queueCapacity);
            IPAddress address;
            if (!IPAddress.TryParse(bindAddress, out address))
                throw new ArgumentException("bind address '" + bindAddress + "' is not an IP address (e.g. 127.0.0.1 or 0.0.0.0)", "bindAddress");
            socket = new Socket(address.AddressFamily, SocketType.Dgram, ProtocolType.Udp);
            try
            {
                socket.Bind(new IPEndPoint(address, port));
                socket.ReceiveTimeout = 200; // ms: lets the thread notice Dispose without Thread.Abort
                socket.ReceiveBufferSize = 1 << 20;
            }
            catch
            {
                socket.Close();
                throw;
            }
            Port = ((IPEndPoint)socket.LocalEndPoint).Port;
            thread = new Thread(Run) { IsBackground = true, Name = "faced VMC receiver" };
            thread.Start();
        }

        /// <summary>The bound UDP port.</summary>
        public int Port { get; private set; }

        public long Packets { get { return Interlocked.Read(ref packets); } }
        public long Frames { get { return Interlocked.Read(ref frames); } }
        /// <summary>Frames dropped because the game thread did not drain the queue in time.</summary>
        public long Dropped { get { return Interlocked.Read(ref dropped); } }
        /// <summary>Datagrams that were not valid OSC.</summary>
        public long Errors { get { return Interlocked.Read(ref errors); } }
        public long Rejected { get { return assembler.Rejected; } }
        public string LastError { get { lock (gate) return lastError; } }

        /// <summary>True when no frame arrived in the last <paramref name="seconds"/> seconds.</summary>
        public bool Stale(double seconds)
        {
            long last = Interlocked.Read(ref lastFrameMs);
            return last < 0 || clock.ElapsedMilliseconds - last > seconds * 1000.0;
        }

        /// <summary>The oldest queued frame, if any.</summary>
        public bool TryDequeue(out VmcFrame frame)
        {
            lock (gate)
            {
                if (queue.Count > 0) { frame = queue.Dequeue(); return true; }
            }
            frame = null;
            return false;
        }

        /// <summary>Drain the queue and return the newest frame, or null when nothing arrived.</summary>
        public VmcFrame TakeLatest()
        {
            VmcFrame latest = null;
            lock (gate)
            {
                while (queue.Count > 0) latest = queue.Dequeue();
            }
            return latest;
        }

        void Run()
        {
            var buffer = new byte[65536];
            EndPoint from = new IPEndPoint(socket.AddressFamily == AddressFamily.InterNetworkV6 ? IPAddress.IPv6Any : IPAddress.Any, 0);
            while (!stopping)
            {
                int n;
                try
                {
                    n = socket.ReceiveFrom(buffer, ref from);
                }
                catch (SocketException err)
                {
                    if (stopping) break;
                    if (err.SocketErrorCode == SocketError.TimedOut || err.SocketErrorCode == SocketError.WouldBlock
                        || err.SocketErrorCode == SocketError.ConnectionReset)
                        continue;
                    Fail("receive failed: " + err.Message);
                    Thread.Sleep(100);
                    continue;
                }
                catch (ObjectDisposedException)
                {
                    break;
                }
                Interlocked.Increment(ref packets);
                VmcFrame frame;
                try
                {
                    frame = assembler.Feed(OscParser.Parse(buffer, n));
                }
                catch (OscFormatException err)
                {
                    Fail("bad datagram of " + n + " bytes: " + err.Message);
                    continue;
                }
                if (frame == null) continue;
                Interlocked.Increment(ref frames);
                Interlocked.Exchange(ref lastFrameMs, clock.ElapsedMilliseconds);
                lock (gate)
                {
                    if (queue.Count >= capacity)
                    {
                        queue.Dequeue();
                        Interlocked.Increment(ref dropped);
                    }
                    queue.Enqueue(frame);
                }
            }
        }

        void Fail(string message)
        {
            Interlocked.Increment(ref errors);
            lock (gate) lastError = message;
        }

        /// <summary>Stop the thread and close the socket (waits at most about 1 s).</summary>
        public void Dispose()
        {
            if (stopping) return;
            stopping = true;
            thread.Join(1000);
            socket.Close();
        }
    }
}
