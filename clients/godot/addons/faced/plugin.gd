@tool
extends EditorPlugin
## Registers the FacedReceiver node type (Add Node > FacedReceiver).


func _enter_tree() -> void:
	add_custom_type("FacedReceiver", "Node", preload("faced_receiver.gd"), null)


func _exit_tree() -> void:
	remove_custom_type("FacedReceiver")
