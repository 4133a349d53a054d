extends Reference
# VMC meaning (Godot 3.2 port of the Godot 4 addon's vmc_state.gd).
#
# Consumes the messages of one datagram at a time (feed(), the output of osc_reader.gd).
# /VMC/Ext/Blend/Val (s, f) values become visible at /VMC/Ext/Blend/Apply;
# /VMC/Ext/Bone/Pos (s, 7 f) for Head, LeftEye and RightEye updates at once; /VMC/Ext/T
# and /VMC/Ext/OK are kept.  Emits `weights` (sender's names, 0..1) and bone poses in
# Unity's frame with Godot conversions.  Wrong argument types are rejected and counted.

const BLEND_VAL := "/VMC/Ext/Blend/Val"
const BLEND_APPLY := "/VMC/Ext/Blend/Apply"
const BONE_POS := "/VMC/Ext/Bone/Pos"
const TIME := "/VMC/Ext/T"
const OK_ADDRESS := "/VMC/Ext/OK"
const BONES := ["Head", "LeftEye", "RightEye"]

var weights: Dictionary = {}
var bones: Dictionary = {}  # bone name -> [px, py, pz, qx, qy, qz, qw] (Unity frame)
var time: float = NAN
var loaded: int = -1
var frames: int = 0
var rejected: int = 0
var last_rejection: String = ""

var _pending: Dictionary = {}


# Feed one datagram's messages; true when it committed something (Apply or a bone).
func feed(messages: Array) -> bool:
	var changed: bool = false
	for m in messages:
		var address: String = m["address"]
		var tags: String = m["tags"]
		var args: Array = m["args"]
		match address:
			BLEND_VAL:
				if tags == "sf":
					_pending[args[0]] = args[1]
				else:
					_reject(address, tags, "(s name, f value)")
			BLEND_APPLY:
				for shape_name in _pending:
					weights[shape_name] = _pending[shape_name]
				_pending.clear()
				changed = true
			BONE_POS:
				if tags != "sfffffff":
					_reject(address, tags, "(s bone, f px py pz qx qy qz qw)")
				elif args[0] in BONES:
					bones[args[0]] = args.slice(1, 7)
					changed = true
			TIME:
				if tags == "f":
					time = args[0]
				else:
					_reject(address, tags, "(f seconds)")
			OK_ADDRESS:
				if tags.begins_with("i"):
					loaded = args[0]
				else:
					_reject(address, tags, "(i loaded, ...)")
	if changed:
		frames += 1
	return changed


# The Godot rotation of a bone: Unity's (x, y, z, w) is Godot's (x, y, -z, -w).
func bone_rotation(bone: String) -> Quat:
	if not bones.has(bone):
		return Quat()
	var p: Array = bones[bone]
	return unity_to_godot_rotation([p[3], p[4], p[5], p[6]])


# The Godot position of a bone: Unity's (x, y, z) is Godot's (x, y, -z).
func bone_position(bone: String) -> Vector3:
	if not bones.has(bone):
		return Vector3()
	var p: Array = bones[bone]
	return Vector3(p[0], p[1], -p[2])


static func unity_to_godot_rotation(q: Array) -> Quat:
	return Quat(q[0], q[1], -q[2], -q[3])


func _reject(address: String, tags: String, expected: String) -> void:
	rejected += 1
	last_rejection = "%s with type tags '%s': expected %s" % [address, tags, expected]
