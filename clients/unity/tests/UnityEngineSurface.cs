// Compile-only stand-in for the few UnityEngine declarations the package's Unity-facing
// scripts use (FacedReceiver.cs, the Demo sample), with Unity's real signatures, so the
// tests can type-check those scripts with mcs where Unity is not installed.  Nothing here
// is ever run: no behaviour is simulated and no test asserts on it.

#pragma warning disable 0649, 0169, 0067
using System;

namespace UnityEngine
{
    public class Object
    {
        public string name;
        public static implicit operator bool(Object o) { throw new NotSupportedException(); }
    }

    public class Component : Object
    {
        public GameObject gameObject;
        public T GetComponent<T>() { throw new NotSupportedException(); }
    }

    public class Behaviour : Component
    {
        public bool enabled;
    }

    public class MonoBehaviour : Behaviour { }
    public sealed class GameObject : Object { }

    public class Transform : Component
    {
        public Quaternion localRotation;
        public Quaternion rotation;
        public Transform parent { get { throw new NotSupportedException(); } }
        public Transform root { get { throw new NotSupportedException(); } }
    }

    public class Renderer : Component { }

    public class SkinnedMeshRenderer : Renderer
    {
        public Mesh sharedMesh;
        public void SetBlendShapeWeight(int index, float value) { throw new NotSupportedException(); }
    }

    public sealed class Mesh : Object
    {
        public int blendShapeCount { get { throw new NotSupportedException(); } }
        public string GetBlendShapeName(int shapeIndex) { throw new NotSupportedException(); }
    }

    public struct Vector3
    {
        public float x, y, z;
        public string ToString(string format) { throw new NotSupportedException(); }
    }

    public struct Quaternion
    {
        public float x, y, z, w;
        public Quaternion(float x, float y, float z, float w) { this.x = x; this.y = y; this.z = z; this.w = w; }
        public static Quaternion identity { get { throw new NotSupportedException(); } }
        public Vector3 eulerAngles { get { throw new NotSupportedException(); } }
        public static Quaternion Slerp(Quaternion a, Quaternion b, float t) { throw new NotSupportedException(); }
        public static Quaternion Inverse(Quaternion rotation) { throw new NotSupportedException(); }
        public static Quaternion operator *(Quaternion lhs, Quaternion rhs) { throw new NotSupportedException(); }
    }

    public struct Rect
    {
        public Rect(float x, float y, float width, float height) { throw new NotSupportedException(); }
    }

    public static class Mathf
    {
        public static float Clamp01(float value) { throw new NotSupportedException(); }
    }

    public static class Debug
    {
        public static void LogError(object message, Object context) { throw new NotSupportedException(); }
    }

    public sealed class GUILayoutOption { }

    public static class GUILayout
    {
        public static void BeginArea(Rect screenRect) { throw new NotSupportedException(); }
        public static void EndArea() { throw new NotSupportedException(); }
        public static void Label(string text, params GUILayoutOption[] options) { throw new NotSupportedException(); }
        public static void BeginHorizontal(params GUILayoutOption[] options) { throw new NotSupportedException(); }
        public static void EndHorizontal() { throw new NotSupportedException(); }
        public static float HorizontalSlider(float value, float leftValue, float rightValue, params GUILayoutOption[] options) { throw new NotSupportedException(); }
        public static GUILayoutOption Width(float width) { throw new NotSupportedException(); }
    }

    [AttributeUsage(AttributeTargets.Class)]
    public sealed class AddComponentMenu : Attribute { public AddComponentMenu(string menuName) { } }

    [AttributeUsage(AttributeTargets.Class)]
    public sealed class DisallowMultipleComponent : Attribute { }

    [AttributeUsage(AttributeTargets.Class, AllowMultiple = true)]
    public sealed class RequireComponent : Attribute { public RequireComponent(Type requiredComponent) { } }

    [AttributeUsage(AttributeTargets.Field)]
    public sealed class TooltipAttribute : Attribute { public TooltipAttribute(string tooltip) { } }

    [AttributeUsage(AttributeTargets.Field)]
    public sealed class RangeAttribute : Attribute { public RangeAttribute(float min, float max) { } }
}
