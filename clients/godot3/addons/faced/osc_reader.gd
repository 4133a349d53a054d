extends Reference
# OSC over UDP for Godot 3.2: the same decoding as the Godot 4 addon's osc_reader.gd.
#
# Consumes UDP datagrams on a PacketPeerUDP that poll() drains without blocking (call it
# from _process; no threads).  Emits, per datagram, an Array of messages, each a
# Dictionary {address: String, tags: String, args: Array}.  Wire rules: strings are
# NUL-terminated and padded to 4 bytes, numbers are big-endian, a bundle is "#bundle\0"
# + an 8-byte timetag + elements prefixed by their int32 size.  A bad datagram is
# dropped, counted in `errors` and described in `last_error`.

const MAX_DEPTH := 8
const SUPPORTED_TAGS := "ifsSbhdtcrmTFNI"

var packets: int = 0
var errors: int = 0
var last_error: String = ""

var _udp := PacketPeerUDP.new()
var _error: String = ""
var _data := PoolByteArray()


func listen(port: int, bind_address: String = "127.0.0.1") -> int:
	close()
	return _udp.listen(port, bind_address)


func close() -> void:
	_udp.close()


func is_listening() -> bool:
	return _udp.is_listening()


# Drain every waiting datagram; returns one message Array per valid datagram.
func poll() -> Array:
	var out: Array = []
	if not _udp.is_listening():
		return out
	while _udp.get_available_packet_count() > 0:
		var packet: PoolByteArray = _udp.get_packet()
		packets += 1
		var messages: Array = parse(packet)
		if _error != "":
			errors += 1
			last_error = _error
			continue
		out.append(messages)
	return out


# Decode one datagram; returns its messages (nested bundles flattened), or [] with
# get_parse_error() describing the problem.
func parse(packet: PoolByteArray) -> Array:
	_error = ""
	_data = packet
	var out: Array = []
	var buf := StreamPeerBuffer.new()
	buf.big_endian = true
	buf.data_array = packet
	_element(buf, 0, packet.size(), out, 0)
	if _error != "":
		return []
	return out


func get_parse_error() -> String:
	return _error


func _fail(message: String) -> void:
	if _error == "":
		_error = message


func _element(buf: StreamPeerBuffer, start: int, end: int, out: Array, depth: int) -> void:
	if end - start < 4:
		_fail("OSC element of %d bytes at offset %d is too short (minimum 4)" % [end - start, start])
		return
	var first: int = _data[start]
	if first == 47:  # '/'
		_message(buf, start, end, out)
	elif first == 35:  # '#'
		_bundle(buf, start, end, out, depth)
	else:
		_fail("byte 0x%02x at offset %d starts neither a message ('/') nor a bundle" % [first, start])


func _bundle(buf: StreamPeerBuffer, start: int, end: int, out: Array, depth: int) -> void:
	if depth >= MAX_DEPTH:
		_fail("bundles nested deeper than %d at offset %d" % [MAX_DEPTH, start])
		return
	if end - start < 16:
		_fail("bundle of %d bytes at offset %d is shorter than its 16-byte header" % [end - start, start])
		return
	if _data.subarray(start, start + 6).get_string_from_ascii() != "#bundle" or _data[start + 7] != 0:
		_fail("element at offset %d starts with '#' but is not '#bundle'" % start)
		return
	var pos: int = start + 16  # tag + timetag; faced sends "immediately"
	while pos < end and _error == "":
		if end - pos < 4:
			_fail("truncated bundle element size at offset %d" % pos)
			return
		buf.seek(pos)
		var size: int = buf.get_32()
		pos += 4
		if size <= 0 or size % 4 != 0 or size > end - pos:
			_fail("bundle element size %d at offset %d is invalid (%d bytes left)" % [size, pos - 4, end - pos])
			return
		_element(buf, pos, pos + size, out, depth + 1)
		pos += size


func _message(buf: StreamPeerBuffer, start: int, end: int, out: Array) -> void:
	var cursor: Array = [start]  # boxed position, advanced by _string and _argument
	var address: String = _string(cursor, start, end, "address")
	var tags: String = ""
	if _error == "" and cursor[0] < end:
		if _data[cursor[0]] != 44:  # ','
			_fail("message %s: type tags at offset %d do not start with ','" % [address, cursor[0]])
		else:
			tags = _string(cursor, start, end, "type tags")
			tags = tags.substr(1, tags.length() - 1)
	var args: Array = []
	for tag in tags:
		if _error != "":
			break
		# The VMC hot path ('f' and 's') inline; every other type in _argument.
		if tag == "f" and end - cursor[0] >= 4:
			buf.seek(cursor[0])
			args.append(buf.get_float())
			cursor[0] += 4
		elif tag == "s":
			args.append(_string(cursor, start, end, "string argument"))
		else:
			args.append(_argument(buf, tag, cursor, start, end, address))
	if _error == "" and cursor[0] > end:
		_fail("message %s: arguments run past the end of the element" % address)
	if _error == "":
		out.append({"address": address, "tags": tags, "args": args})


func _argument(buf: StreamPeerBuffer, tag: String, cursor: Array, start: int, end: int, address: String):
	if not tag in SUPPORTED_TAGS:
		_fail("message %s: unsupported type tag '%s' (supported: %s)" % [address, tag, SUPPORTED_TAGS])
		return null
	var pos: int = cursor[0]
	var need: int = 0
	if tag in "hdt":
		need = 8
	elif tag in "ifcrmb":
		need = 4
	if end - pos < need:
		_fail("message %s: argument '%s' at offset %d needs %d bytes, %d left" % [address, tag, pos, need, end - pos])
		return null
	cursor[0] = pos + need
	buf.seek(pos)
	var value = null
	match tag:
		"i", "c":
			value = buf.get_32()
		"r", "m":
			value = buf.get_u32()
		"f":
			value = buf.get_float()
		"h", "t":
			value = buf.get_64()
		"d":
			value = buf.get_double()
		"s", "S":
			value = _string(cursor, start, end, "string argument")
		"b":
			var n: int = buf.get_32()
			if n < 0 or n > end - pos - 4:
				_fail("message %s: blob of %d bytes at offset %d exceeds the element" % [address, n, pos])
			else:
				value = PoolByteArray() if n == 0 else _data.subarray(pos + 4, pos + 3 + n)
				cursor[0] = pos + 4 + ((n + 3) & ~3)
		"T":
			value = true
		"F":
			value = false
		"I":
			value = "impulse"
	return value


func _string(cursor: Array, start: int, end: int, what: String) -> String:
	var pos: int = cursor[0]
	# OSC pads strings with 1-4 NULs to a 4-byte boundary (relative to the element
	# start), so only the last byte of each 4-byte block needs looking at first.
	var zero: int = -1
	var block_end: int = start + ((pos - start) | 3)
	while block_end < end:
		if _data[block_end] == 0:
			zero = block_end
			while zero > pos and _data[zero - 1] == 0:
				zero -= 1
			break
		block_end += 4
	if zero < 0:
		_fail("%s at offset %d has no NUL terminator inside the element" % [what, pos])
		return ""
	var next: int = start + ((zero - start + 4) & ~3)
	if next > end:
		_fail("%s at offset %d is missing its padding" % [what, zero])
		return ""
	cursor[0] = next
	if zero == pos:
		return ""
	return _data.subarray(pos, zero - 1).get_string_from_utf8()
