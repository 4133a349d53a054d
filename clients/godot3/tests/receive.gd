extends SceneTree
# Test driver: runs the Godot 3 FacedReceiver headless and prints what it applied.
#
#   godot3-server --script tests/receive.gd -- PORT FRAMES TIMEOUT_S SHAPES [neg_z] [twisted] [vrm]
#
# Builds a MeshInstance whose blend shapes are named SHAPES (comma-separated, any
# spelling) and a Skeleton with Hips and Head bones, attaches a FacedReceiver listening
# on 127.0.0.1:PORT, and prints one JSON line per applied frame: the weights received,
# the values read back from the mesh's blend shapes and the Head bone's pose (and its
# global pose and global rest; "twisted" gives Hips and Head non-identity rests; "vrm"
# builds a VRM-like humanoid chain Hips-Spine-Chest-Neck-Head with LeftEye/RightEye at
# their rest offsets and also prints the eyes' and the head's global poses).  Floats
# are printed as their float32 bit patterns (Godot 3's JSON keeps only 6 digits).
# Ends after FRAMES frames or TIMEOUT_S seconds with a {"done": ...} line.

const FacedReceiver = preload("../addons/faced/faced_receiver.gd")

var receiver: Node
var shapes: PoolStringArray
var wanted: int = 1
var deadline_ms: int = 0
var printed: int = 0
var bits_buffer := StreamPeerBuffer.new()


func _init() -> void:
	Engine.target_fps = 200
	var args: Array = _user_args()
	if args.size() < 4:
		printerr("usage: receive.gd -- PORT FRAMES TIMEOUT_S SHAPES [neg_z]")
		quit(64)
		return
	var port: int = int(args[0])
	wanted = int(args[1])
	deadline_ms = OS.get_ticks_msec() + int(float(args[2]) * 1000.0)
	shapes = String(args[3]).split(",", false)

	var world := Node.new()
	world.name = "World"
	var face := MeshInstance.new()
	face.name = "Face"
	face.mesh = _mesh_with_shapes(shapes)
	world.add_child(face)
	var skeleton := Skeleton.new()
	skeleton.name = "Skeleton"
	var flags: Array = args.slice(4, args.size() - 1) if args.size() > 4 else []
	if "vrm" in flags:
		_vrm_skeleton(skeleton)
	else:
		skeleton.add_bone("Hips")
		skeleton.add_bone("Head")
		skeleton.set_bone_parent(1, 0)
	if "twisted" in flags:
		skeleton.set_bone_rest(0, Transform(Basis(Vector3(1, 0, 0), 0.7), Vector3(0, 1, 0)))
		skeleton.set_bone_rest(1, Transform(Basis(Vector3(0.3, 0.9, 0.3).normalized(), -0.5), Vector3(0, 0.5, 0)))
	world.add_child(skeleton)

	receiver = FacedReceiver.new()
	receiver.name = "FacedReceiver"
	receiver.port = port
	receiver.mesh_path = NodePath("../Face")
	receiver.skeleton_path = NodePath("../Skeleton")
	receiver.model_faces_positive_z = not "neg_z" in flags
	world.add_child(receiver)
	root.add_child(world)
	receiver.connect("frame_received", self, "_on_frame")
	if receiver.listen_error != OK:
		_finish(3)
		return
	print(to_json({"listening": port}))


func _idle(_delta: float) -> bool:
	if OS.get_ticks_msec() > deadline_ms:
		_finish(3)
	return false


func _on_frame(weights: Dictionary) -> void:
	if printed >= wanted:
		return
	var face: MeshInstance = receiver.get_node("../Face")
	var skeleton: Skeleton = receiver.get_node("../Skeleton")
	var received := {}
	for k in weights:
		received[k] = _bits(weights[k])
	var applied := {}
	for shape in shapes:
		applied[shape] = _bits(face.get("blend_shapes/" + shape))
	var head: int = skeleton.find_bone("Head")
	var q: Quat = skeleton.get_bone_pose(head).basis.get_rotation_quat()
	var g: Quat = skeleton.get_bone_global_pose(head).basis.get_rotation_quat()
	var r: Quat = _global_rest(skeleton, head).basis.get_rotation_quat()
	var globals := {}
	for bone in ["Head", "LeftEye", "RightEye"]:
		var idx: int = skeleton.find_bone(bone)
		if idx < 0:
			continue
		var pose: Transform = skeleton.get_bone_global_pose(idx)
		var rest: Transform = _global_rest(skeleton, idx)
		var pq: Quat = pose.basis.get_rotation_quat()
		var rq: Quat = rest.basis.get_rotation_quat()
		globals[bone] = {
			"rotation": [_bits(pq.x), _bits(pq.y), _bits(pq.z), _bits(pq.w)],
			"rest_rotation": [_bits(rq.x), _bits(rq.y), _bits(rq.z), _bits(rq.w)],
			"origin": [_bits(pose.origin.x), _bits(pose.origin.y), _bits(pose.origin.z)],
			"rest_origin": [_bits(rest.origin.x), _bits(rest.origin.y), _bits(rest.origin.z)],
		}
	var sent := {}
	for bone in receiver.state.bones:
		var values: Array = []
		for v in receiver.state.bones[bone]:
			values.append(_bits(v))
		sent[bone] = values
	print(to_json({
		"frame": receiver.state.frames,
		"t": _bits(receiver.state.time),
		"loaded": receiver.state.loaded,
		"received": received,
		"applied": applied,
		"head_pose": [_bits(q.x), _bits(q.y), _bits(q.z), _bits(q.w)],
		"head_global": [_bits(g.x), _bits(g.y), _bits(g.z), _bits(g.w)],
		"head_global_rest": [_bits(r.x), _bits(r.y), _bits(r.z), _bits(r.w)],
		"bones": sent,
		"globals": globals,
		"unmatched": receiver.unmatched.keys(),
	}))
	printed += 1
	if printed >= wanted:
		_finish(0)


func _finish(code: int) -> void:
	print(to_json({"done": {
		"frames": printed,
		"packets": receiver.reader.packets if receiver else 0,
		"errors": receiver.reader.errors if receiver else 0,
		"last_error": receiver.reader.last_error if receiver else "",
		"rejected": receiver.state.rejected if receiver else 0,
		"listen_error": receiver.listen_error if receiver else -1,
	}}))
	quit(code)


func _bits(x: float) -> int:
	bits_buffer.clear()
	bits_buffer.big_endian = true
	bits_buffer.put_float(x)
	bits_buffer.seek(0)
	return bits_buffer.get_u32()


func _user_args() -> Array:
	var all: Array = Array(OS.get_cmdline_args())
	var i: int = all.find("--")
	return all.slice(i + 1, all.size() - 1) if i >= 0 and i < all.size() - 1 else []


func _mesh_with_shapes(names: PoolStringArray) -> ArrayMesh:
	var mesh := ArrayMesh.new()
	var arrays: Array = []
	arrays.resize(Mesh.ARRAY_MAX)
	arrays[Mesh.ARRAY_VERTEX] = PoolVector3Array([Vector3(0, 0, 0), Vector3(1, 0, 0), Vector3(0, 1, 0)])
	var blend: Array = []
	for n in names:
		mesh.add_blend_shape(n)
		var b: Array = []
		b.resize(Mesh.ARRAY_MAX)
		b[Mesh.ARRAY_VERTEX] = PoolVector3Array([Vector3(0, 0, 0.1), Vector3(1, 0, 0), Vector3(0, 1, 0)])
		blend.append(b)
	mesh.add_surface_from_arrays(Mesh.PRIMITIVE_TRIANGLES, arrays, blend)
	return mesh


# A VRM-like humanoid (faced's template: VRM Add-on for Blender defaults, 1.70 m), rest
# offsets in Godot's frame (Unity's z negated), identity rest rotations.
func _vrm_skeleton(skeleton: Skeleton) -> void:
	var bones := [
		["Hips", -1, Vector3(0, 0.85, 0)], ["Spine", 0, Vector3(0, 0.1594, 0)],
		["Chest", 1, Vector3(0, 0.1198, 0)], ["Neck", 2, Vector3(0, 0.2875, 0)],
		["Head", 3, Vector3(0, 0.1417, 0)], ["LeftEye", 4, Vector3(-0.0283, 0.0354, 0)],
		["RightEye", 4, Vector3(0.0283, 0.0354, 0)],
	]
	for i in range(bones.size()):
		skeleton.add_bone(bones[i][0])
		if bones[i][1] >= 0:
			skeleton.set_bone_parent(i, bones[i][1])
		skeleton.set_bone_rest(i, Transform(Basis(), bones[i][2]))


func _global_rest(skeleton: Skeleton, idx: int) -> Transform:
	var t: Transform = skeleton.get_bone_rest(idx)
	var p: int = skeleton.get_bone_parent(idx)
	while p >= 0:
		t = skeleton.get_bone_rest(p) * t
		p = skeleton.get_bone_parent(p)
	return t
