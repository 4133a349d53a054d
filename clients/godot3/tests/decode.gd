extends SceneTree
# Test driver: decodes OSC datagrams from files with the Godot 3 osc_reader.gd and
# vmc_state.gd and prints one JSON line per file.
#
#   godot3-server --script tests/decode.gd -- FILE...     (decode datagrams)
#   godot3-server --script tests/decode.gd -- --keys NAME... (blend shape name keys)
#   godot3-server --script tests/decode.gd -- --bench N FILE (time parse + VMC assembly)
#
# Output per file: {"file", "messages": [{"address", "tags", "args"}], "frame": {...}} or
# {"file", "error"}.  float32 values ('f' arguments, weights, bone values, time) are
# printed as their bit patterns (Godot 3's JSON keeps only 6 digits); blobs as hex.

const OscReader = preload("../addons/faced/osc_reader.gd")
const VmcState = preload("../addons/faced/vmc_state.gd")
const BlendShapeNames = preload("../addons/faced/blend_shape_names.gd")

var bits_buffer := StreamPeerBuffer.new()


func _init() -> void:
	var all: Array = Array(OS.get_cmdline_args())
	var i: int = all.find("--")
	var args: Array = all.slice(i + 1, all.size() - 1) if i >= 0 and i < all.size() - 1 else []
	if args.size() > 0 and args[0] == "--keys":
		var keys := {}
		for j in range(1, args.size()):
			keys[args[j]] = BlendShapeNames.key(args[j])
		print(to_json(keys))
		quit(0)
		return
	if args.size() == 3 and args[0] == "--bench":
		_bench(int(args[1]), args[2])
		quit(0)
		return
	var reader = OscReader.new()
	for path in args:
		var f := File.new()
		if f.open(path, File.READ) != OK:
			print(to_json({"file": path, "error": "cannot open"}))
			continue
		var data: PoolByteArray = f.get_buffer(f.get_len())
		f.close()
		var messages: Array = reader.parse(data)
		if reader.get_parse_error() != "":
			print(to_json({"file": path, "error": reader.get_parse_error()}))
			continue
		var printed: Array = []
		for m in messages:
			var out_args: Array = []
			for k in range(m["args"].size()):
				out_args.append(_value(m["tags"][k], m["args"][k]))
			printed.append({"address": m["address"], "tags": m["tags"], "args": out_args})
		var state = VmcState.new()
		var frame = null
		if state.feed(messages):
			frame = _frame(state)
		print(to_json({"file": path, "messages": printed, "frame": frame}))
	quit(0)


func _bench(n: int, path: String) -> void:
	var f := File.new()
	f.open(path, File.READ)
	var data: PoolByteArray = f.get_buffer(f.get_len())
	f.close()
	var reader = OscReader.new()
	var state = VmcState.new()
	var samples: Array = []
	for i in range(n):
		var t0: int = OS.get_ticks_usec()
		var ok: bool = state.feed(reader.parse(data))
		samples.append(OS.get_ticks_usec() - t0)
		if not ok:
			printerr("no frame from ", path)
			return
	samples.sort()
	var p99: int = samples[min(n - 1, int(n * 0.99))]
	print(to_json({"bytes": data.size(), "n": n, "median_us": samples[n / 2], "p99_us": p99}))


func _frame(state) -> Dictionary:
	var weights := {}
	for k in state.weights:
		weights[k] = _bits(state.weights[k])
	var out := {"t": _bits(state.time), "loaded": state.loaded, "weights": weights}
	for pair in [["Head", "head"], ["LeftEye", "left_eye"], ["RightEye", "right_eye"]]:
		if state.bones.has(pair[0]):
			var values: Array = []
			for v in state.bones[pair[0]]:
				values.append(_bits(v))
			out[pair[1]] = values
		else:
			out[pair[1]] = null
	return out


func _value(tag: String, v):
	match tag:
		"f":
			return _bits(v)
		"b":
			return v.hex_encode()
		"h", "t":
			return str(v)
	return v


func _bits(x: float) -> int:
	bits_buffer.clear()
	bits_buffer.big_endian = true
	bits_buffer.put_float(x)
	bits_buffer.seek(0)
	return bits_buffer.get_u32()
