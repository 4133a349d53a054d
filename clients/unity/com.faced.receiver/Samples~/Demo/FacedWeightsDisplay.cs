// Demo: shows what faced sends (weight bars, head rotation, receiver counters) on screen.
//
// Consumes the FacedReceiver on the same GameObject; emits only an OnGUI overlay.  Put it
// next to a FacedReceiver to see the stream before (or while) a character is wired up.

using System.Linq;
using Faced;
using UnityEngine;

[RequireComponent(typeof(FacedReceiver))]
public sealed class FacedWeightsDisplay : MonoBehaviour
{
    [Tooltip("Show at most this many of the strongest weights.")]
    public int rows = 16;

    FacedReceiver receiver;

    void Awake()
    {
        receiver = GetComponent<FacedReceiver>();
    }

    void OnGUI()
    {
        var frame = receiver.LastFrame;
        var r = receiver.Receiver;
        GUILayout.BeginArea(new Rect(10, 10, 360, 40 + rows * 22));
        if (r == null)
        {
            GUILayout.Label("faced receiver is not listening (see the Console)");
        }
        else
        {
            GUILayout.Label("port " + r.Port + "  frames " + r.Frames + "  dropped " + r.Dropped
                            + "  errors " + r.Errors + (r.Stale(1.0) ? "  (no data: is faced running?)" : ""));
        }
        if (frame != null)
        {
            foreach (var kv in frame.Weights.OrderByDescending(kv => kv.Value).Take(rows))
            {
                GUILayout.BeginHorizontal();
                GUILayout.Label(kv.Key, GUILayout.Width(150));
                GUILayout.HorizontalSlider(kv.Value, 0f, 1f, GUILayout.Width(160));
                GUILayout.EndHorizontal();
            }
            if (frame.HasHead)
            {
                var q = new Quaternion(frame.Head.Qx, frame.Head.Qy, frame.Head.Qz, frame.Head.Qw);
                GUILayout.Label("head " + q.eulerAngles.ToString("F1"));
            }
        }
        GUILayout.EndArea();
    }
}
