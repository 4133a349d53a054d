extends Node3D
## faced demo: builds a procedural head with a few ARKit blend shapes and a Head bone,
## then lets the FacedReceiver drive it and lists the strongest weights on screen.
##
## Consumes the FacedReceiver's [code]frame_received[/code] signal; emits a Label text.
## Start faced ([code]faced run[/code]) and press Play: its vmc sink sends to 39539.

## Blend shapes of the demo head: name -> [centre, radius, offset] of a displaced region.
const SHAPES := {
	"jawOpen": [Vector3(0, -0.25, 0.35), 0.35, Vector3(0, -0.12, 0)],
	"mouthSmileLeft": [Vector3(0.12, -0.2, 0.42), 0.12, Vector3(0.03, 0.05, 0)],
	"mouthSmileRight": [Vector3(-0.12, -0.2, 0.42), 0.12, Vector3(-0.03, 0.05, 0)],
	"eyeBlinkLeft": [Vector3(0.15, 0.12, 0.42), 0.1, Vector3(0, -0.04, 0.02)],
	"eyeBlinkRight": [Vector3(-0.15, 0.12, 0.42), 0.1, Vector3(0, -0.04, 0.02)],
	"browInnerUp": [Vector3(0, 0.25, 0.42), 0.15, Vector3(0, 0.05, 0)],
	"cheekPuff": [Vector3(0, -0.15, 0.3), 0.3, Vector3(0, 0, 0.04)],
}

@onready var _skeleton: Skeleton3D = $Skeleton3D
@onready var _attachment: BoneAttachment3D = $Skeleton3D/HeadAttachment
@onready var _face: MeshInstance3D = $Skeleton3D/HeadAttachment/Face
@onready var _receiver: Node = $FacedReceiver
@onready var _label: Label = $Weights


func _ready() -> void:
	_skeleton.add_bone("Head")  # returns void before Godot 4.3: look the index up
	_skeleton.set_bone_rest(_skeleton.find_bone("Head"), Transform3D.IDENTITY)
	_attachment.bone_name = "Head"
	_face.mesh = build_head()
	_receiver.rebuild_shapes()
	_receiver.frame_received.connect(_on_frame)


## A sphere whose blend shapes push the vertices near each region's centre.
func build_head() -> ArrayMesh:
	var sphere := SphereMesh.new()
	sphere.radius = 0.5
	sphere.height = 1.1
	var arrays: Array = sphere.get_mesh_arrays()
	var base: PackedVector3Array = arrays[Mesh.ARRAY_VERTEX]
	var result := ArrayMesh.new()
	var shapes: Array = []
	for shape_name in SHAPES:
		result.add_blend_shape(shape_name)
		var spec: Array = SHAPES[shape_name]
		var moved := PackedVector3Array()
		moved.resize(base.size())
		for i in base.size():
			var d: float = base[i].distance_to(spec[0])
			var falloff: float = clampf(1.0 - d / spec[1], 0.0, 1.0)
			moved[i] = base[i] + spec[2] * falloff
		var shape: Array = []
		shape.resize(Mesh.ARRAY_MAX)
		shape[Mesh.ARRAY_VERTEX] = moved
		shape[Mesh.ARRAY_NORMAL] = arrays[Mesh.ARRAY_NORMAL]
		shape[Mesh.ARRAY_TANGENT] = arrays[Mesh.ARRAY_TANGENT]
		shapes.append(shape)
	result.add_surface_from_arrays(Mesh.PRIMITIVE_TRIANGLES, arrays, shapes)
	return result


func _on_frame(weights: Dictionary) -> void:
	var names: Array = weights.keys()
	names.sort_custom(func(a, b): return weights[a] > weights[b])
	var lines: PackedStringArray = ["faced -> port %d" % _receiver.port]
	for shape_name in names.slice(0, 12):
		lines.append("%-20s %s" % [shape_name, "#".repeat(int(weights[shape_name] * 20.0))])
	if not _receiver.unmatched.is_empty():
		lines.append("not on this mesh: %d names" % _receiver.unmatched.size())
	_label.text = "\n".join(lines)
