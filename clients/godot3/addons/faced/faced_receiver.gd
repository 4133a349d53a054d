extends Node
# Applies faced's VMC stream to a character (Godot 3.2 port of the Godot 4 addon's
# faced_receiver.gd): blend shapes by name and a head bone.
#
# Consumes VMC over OSC/UDP (faced's vmc sink, default 127.0.0.1:39539), polled in
# _process without threads.  Emits, each frame that arrives, the weights (0..1) onto
# every blend shape of the MeshInstance at `mesh_path` whose name matches (case-
# insensitive, _L/_R tolerant), and the Head rotation onto `head_bone` of the Skeleton
# at `skeleton_path`: the bone turns from its rest pose about the skeleton's axes.
# Signals frame_received(weights).

signal frame_received(weights)

const OscReader = preload("osc_reader.gd")
const VmcState = preload("vmc_state.gd")
const BlendShapeNames = preload("blend_shape_names.gd")

export var port: int = 39539
export var bind_address: String = "127.0.0.1"
export var mesh_path: NodePath
export var skeleton_path: NodePath
export var head_bone: String = "Head"
export var left_eye_bone: String = "LeftEye"
export var right_eye_bone: String = "RightEye"
# True for characters facing +Z (glTF imports, faced's reference head); false for
# characters built facing -Z, which take VMC's plain (x, y, -z, -w) conversion.
export var model_faces_positive_z: bool = true
export(float, 0.0, 0.95) var smoothing: float = 0.0

var reader = OscReader.new()
var state = VmcState.new()
var unmatched: Dictionary = {}
var listen_error: int = OK

var _mesh: MeshInstance
var _skeleton: Skeleton
var _shape_names: Dictionary = {}  # key -> Array of blend shape names on the mesh
var _key_of: Dictionary = {}
var _current: Dictionary = {}


func _ready() -> void:
	rebuild_shapes()
	listen_error = reader.listen(port, bind_address)
	if listen_error != OK:
		push_error("faced: cannot listen on %s:%d (error %d)" % [bind_address, port, listen_error])


func _exit_tree() -> void:
	reader.close()


func _process(_delta: float) -> void:
	var applied: bool = false
	for messages in reader.poll():
		if state.feed(messages):
			applied = true
	if applied:
		_apply()
		emit_signal("frame_received", state.weights)


func rebuild_shapes() -> void:
	_shape_names.clear()
	_key_of.clear()
	unmatched.clear()
	_mesh = null
	_skeleton = null
	if not mesh_path.is_empty():
		_mesh = get_node_or_null(mesh_path) as MeshInstance
	if not skeleton_path.is_empty():
		_skeleton = get_node_or_null(skeleton_path) as Skeleton
	if _mesh == null or _mesh.mesh == null:
		return
	var array_mesh := _mesh.mesh as ArrayMesh
	if array_mesh == null:
		push_warning("faced: %s has no ArrayMesh; blend shapes cannot be matched" % _mesh.name)
		return
	for i in range(array_mesh.get_blend_shape_count()):
		var shape: String = array_mesh.get_blend_shape_name(i)
		var k: String = BlendShapeNames.key(shape)
		if not _shape_names.has(k):
			_shape_names[k] = []
		_shape_names[k].append(shape)


func _apply() -> void:
	var keep: float = smoothing
	for shape_name in state.weights:
		if not _key_of.has(shape_name):
			_key_of[shape_name] = BlendShapeNames.key(shape_name)
		var k: String = _key_of[shape_name]
		if not _shape_names.has(k):
			unmatched[shape_name] = true
			continue
		var value: float = clamp(state.weights[shape_name], 0.0, 1.0)
		if keep > 0.0 and _current.has(k):
			value = _current[k] * keep + value * (1.0 - keep)
		_current[k] = value
		for shape in _shape_names[k]:
			_mesh.set("blend_shapes/" + shape, value)
	if _skeleton == null:
		return
	_apply_bone(head_bone, "Head", keep)
	_apply_bone(left_eye_bone, "LeftEye", keep)
	_apply_bone(right_eye_bone, "RightEye", keep)


func _apply_bone(bone_name: String, vmc_bone: String, keep: float) -> void:
	if bone_name == "" or not state.bones.has(vmc_bone):
		return
	var idx: int = _skeleton.find_bone(bone_name)
	if idx < 0:
		return
	# faced's rotation is about the character's (skeleton's) axes; a Godot 3 pose is
	# relative to the rest: global = parent * rest * pose must become q * parent * rest.
	var q: Quat = model_rotation(state.bone_rotation(vmc_bone))
	var rest: Quat = _skeleton.get_bone_rest(idx).basis.get_rotation_quat()
	var parent: Quat = _parent_model_rest(idx)
	var pose: Quat = rest.inverse() * parent.inverse() * q * parent * rest
	if keep > 0.0:
		pose = pose.slerp(_skeleton.get_bone_pose(idx).basis.get_rotation_quat(), keep)
	_skeleton.set_bone_pose(idx, Transform(Basis(pose), Vector3()))


# The rest rotation of a bone's parent in skeleton space (identity for a root bone).
func _parent_model_rest(idx: int) -> Quat:
	var q := Quat()
	var p: int = _skeleton.get_bone_parent(idx)
	while p >= 0:
		q = _skeleton.get_bone_rest(p).basis.get_rotation_quat() * q
		p = _skeleton.get_bone_parent(p)
	return q


# The rotation to apply in the model's frame, from VMC's Godot conversion (x, y, -z, -w):
# a +Z-facing model needs it turned half a turn about Y.
func model_rotation(godot_q: Quat) -> Quat:
	if model_faces_positive_z:
		return Quat(-godot_q.x, godot_q.y, -godot_q.z, godot_q.w)
	return godot_q
