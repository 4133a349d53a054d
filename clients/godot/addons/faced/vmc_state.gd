extends RefCounted
## VMC (Virtual Motion Capture protocol) meaning: OSC messages to a face state.
##
## Consumes the messages of one datagram at a time ([method feed], the output of
## osc_reader.gd).  [code]/VMC/Ext/Blend/Val (s, f)[/code] values become visible at
## [code]/VMC/Ext/Blend/Apply[/code]; [code]/VMC/Ext/Bone/Pos (s, 7 f)[/code] for Head,
## LeftEye and RightEye updates at once; [code]/VMC/Ext/T[/code] and
## [code]/VMC/Ext/OK[/code] are kept.  Emits [member weights] (sender's names, 0..1) and
## bone poses in Unity's frame with Godot conversions.  Wrong argument types are
## rejected and counted (as EVMC4U does); unknown addresses are ignored.

const BLEND_VAL := "/VMC/Ext/Blend/Val"
const BLEND_APPLY := "/VMC/Ext/Blend/Apply"
const BONE_POS := "/VMC/Ext/Bone/Pos"
const TIME := "/VMC/Ext/T"
const OK_ADDRESS := "/VMC/Ext/OK"
const BONES := ["Head", "LeftEye", "RightEye"]

## Applied weights by the sender's names.
var weights: Dictionary = {}
## Bone name -> [code][px, py, pz, qx, qy, qz, qw][/code] as sent (Unity's frame).
var bones: Dictionary = {}
## The sender's /VMC/Ext/T (seconds), NAN until one arrives.
var time: float = NAN
## /VMC/Ext/OK loaded flag, -1 until one arrives.
var loaded: int = -1
## Frames assembled so far.
var frames: int = 0
## Messages rejected for wrong argument types.
var rejected: int = 0
## The last rejection.
var last_rejection: String = ""

var _pending: Dictionary = {}


## Feed one datagram's messages; true when it committed something (Apply or a bone).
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
					bones[args[0]] = args.slice(1)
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


## The Godot rotation of a bone ([code]Quaternion.IDENTITY[/code] if never sent).
## Unity is left-handed: Godot gets rot (x, y, -z, -w).
func bone_rotation(bone: String) -> Quaternion:
	if not bones.has(bone):
		return Quaternion.IDENTITY
	return unity_to_godot_rotation(bones[bone].slice(3, 7))


## The Godot position of a bone: Unity's (x, y, z) is Godot's (x, y, -z).
func bone_position(bone: String) -> Vector3:
	if not bones.has(bone):
		return Vector3.ZERO
	var p: Array = bones[bone]
	return Vector3(p[0], p[1], -p[2])


## Unity quaternion [code][x, y, z, w][/code] to Godot: (x, y, -z, -w).
static func unity_to_godot_rotation(q: Array) -> Quaternion:
	return Quaternion(q[0], q[1], -q[2], -q[3])


func _reject(address: String, tags: String, expected: String) -> void:
	rejected += 1
	last_rejection = "%s with type tags '%s': expected %s" % [address, tags, expected]
