extends Reference
# Blendshape name matching (Godot 3.2 port of the Godot 4 addon's blend_shape_names.gd).
#
# key() drops a "prefix." namespace, maps a side suffix written with a separator (_L, .R,
# -l, " Left", _right) to left/right, removes the separators _ . - space and lower-cases:
# eyeBlinkLeft, EyeBlinkLeft, eyeBlink_L and EYEBLINK_LEFT share the key "eyeblinkleft".

const _SEPARATORS := "_.- "


static func key(shape_name: String) -> String:
	var s: String = shape_name.strip_edges()
	if s == "":
		return ""
	var dot: int = s.find_last(".")
	if dot >= 0 and dot < s.length() - 1:
		var after: String = s.substr(dot + 1, s.length() - dot - 1)
		if not _is_side(after):
			s = after
	var side: String = ""
	var sep: int = _last_separator(s)
	if sep > 0:
		var tail: String = s.substr(sep + 1, s.length() - sep - 1)
		if _is_side(tail):
			side = "left" if tail.to_lower().begins_with("l") else "right"
			s = s.substr(0, sep)
	var out: String = ""
	for c in s:
		if not c in _SEPARATORS:
			out += c.to_lower()
	return out + side


static func _is_side(text: String) -> bool:
	var low: String = text.to_lower()
	return low == "l" or low == "r" or low == "left" or low == "right"


static func _last_separator(text: String) -> int:
	for i in range(text.length() - 1, -1, -1):
		if text[i] in _SEPARATORS:
			return i
	return -1
