extends Node
## Applies faced's VMC stream to a character: blend shapes by name and a head bone.
##
## Consumes VMC over OSC/UDP (faced's [code]vmc[/code] sink, default 127.0.0.1:39539),
## polled in [code]_process[/code] without threads.  Emits, each frame that arrives,
## the weights (0..1) onto every blend shape of [member mesh] whose name matches
## (case-insensitive, [code]_L[/code]/[code]_R[/code] tolerant, see
## blend_shape_names.gd), and the Head rotation onto [member head_bone] of
## [member skeleton]: the bone turns from its rest pose about the skeleton's axes.
## Signals [signal frame_received].

## Emitted after a frame was applied, with the weights by the sender's names.
signal frame_received(weights: Dictionary)

const OscReader := preload("osc_reader.gd")
const VmcState := preload("vmc_state.gd")
const BlendShapeNames := preload("blend_shape_names.gd")

## UDP port faced's vmc sink sends to (VMC's Marionette port is 39539).
@export var port: int = 39539
## Address to listen on: 127.0.0.1 for this machine, 0.0.0.0 for the network.
@export var bind_address: String = "127.0.0.1"
## The mesh whose blend shapes follow the face.
@export var mesh: MeshInstance3D
## The skeleton that holds the head (and eye) bones.
@export var skeleton: Skeleton3D
## Name of the head bone in [member skeleton].
@export var head_bone: String = "Head"
## Names of the eye bones ("" to leave the eyes alone).
@export var left_eye_bone: String = "LeftEye"
@export var right_eye_bone: String = "RightEye"
## True for characters facing +Z (glTF imports, faced's reference head); false for
## characters built facing Godot's forward, -Z, which take VMC's plain conversion.
@export var model_faces_positive_z: bool = true
## 0 applies each frame as it is; towards 1 smooths more (per frame).
@export_range(0.0, 0.95) var smoothing: float = 0.0

## The UDP reader (counters: packets, errors, last_error).
var reader: OscReader = OscReader.new()
## The VMC state (weights, bones, time, rejected).
var state: VmcState = VmcState.new()
## Incoming names that matched no blend shape.
var unmatched: Dictionary = {}

var _shape_index: Dictionary = {}  # key -> Array[int] of blend shape indices
var _key_of: Dictionary = {}  # sender name -> key
var _current: Dictionary = {}  # key -> applied value


func _ready() -> void:
	if Engine.is_editor_hint():
		return
	rebuild_shapes()
	var err: Error = reader.listen(port, bind_address)
	if err != OK:
		push_error("faced: cannot listen on %s:%d (error %d)" % [bind_address, port, err])


func _exit_tree() -> void:
	reader.close()


func _process(_delta: float) -> void:
	if Engine.is_editor_hint():
		return
	var applied: bool = false
	for messages in reader.poll():
		if state.feed(messages):
			applied = true
	if applied:
		_apply()
		frame_received.emit(state.weights)


## Rebuild the name table (call after changing [member mesh] at run time).
func rebuild_shapes() -> void:
	_shape_index.clear()
	_key_of.clear()
	unmatched.clear()
	if mesh == null or mesh.mesh == null:
		return
	var array_mesh := mesh.mesh as ArrayMesh
	if array_mesh == null:
		push_warning("faced: %s has no ArrayMesh; blend shapes cannot be matched" % mesh.name)
		return
	for i in array_mesh.get_blend_shape_count():
		var k: String = BlendShapeNames.key(array_mesh.get_blend_shape_name(i))
		if not _shape_index.has(k):
			_shape_index[k] = []
		_shape_index[k].append(i)


func _apply() -> void:
	var keep: float = smoothing
	for shape_name in state.weights:
		if not _key_of.has(shape_name):
			_key_of[shape_name] = BlendShapeNames.key(shape_name)
		var k: String = _key_of[shape_name]
		if not _shape_index.has(k):
			unmatched[shape_name] = true
			continue
		var value: float = clampf(state.weights[shape_name], 0.0, 1.0)
		if keep > 0.0 and _current.has(k):
			value = _current[k] * keep + value * (1.0 - keep)
		_current[k] = value
		for i in _shape_index[k]:
			mesh.set_blend_shape_value(i, value)
	if skeleton == null:
		return
	_apply_bone(head_bone, "Head", keep)
	_apply_bone(left_eye_bone, "LeftEye", keep)
	_apply_bone(right_eye_bone, "RightEye", keep)


func _apply_bone(bone_name: String, vmc_bone: String, keep: float) -> void:
	if bone_name == "" or not state.bones.has(vmc_bone):
		return
	var idx: int = skeleton.find_bone(bone_name)
	if idx < 0:
		return
	# faced's rotation is about the character's (skeleton's) axes: conjugate it into the
	# bone's parent space so any bone orientation turns the right way.
	var q: Quaternion = model_rotation(state.bone_rotation(vmc_bone))
	var rest: Quaternion = skeleton.get_bone_rest(idx).basis.get_rotation_quaternion()
	var parent: Quaternion = _parent_model_rest(idx)
	var target: Quaternion = parent.inverse() * q * parent * rest
	if keep > 0.0:
		target = target.slerp(skeleton.get_bone_pose_rotation(idx), keep)
	skeleton.set_bone_pose_rotation(idx, target)


# The rest rotation of a bone's parent in skeleton space (identity for a root bone).
func _parent_model_rest(idx: int) -> Quaternion:
	var q := Quaternion.IDENTITY
	var p: int = skeleton.get_bone_parent(idx)
	while p >= 0:
		q = skeleton.get_bone_rest(p).basis.get_rotation_quaternion() * q
		p = skeleton.get_bone_parent(p)
	return q


## The rotation to apply in the model's frame, from VMC's Godot conversion
## (x, y, -z, -w): a +Z-facing model needs it turned half a turn about Y.
func model_rotation(godot_q: Quaternion) -> Quaternion:
	if model_faces_positive_z:
		return Quaternion(-godot_q.x, godot_q.y, -godot_q.z, godot_q.w)
	return godot_q
