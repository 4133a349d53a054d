extends RefCounted
## OSC over UDP: receives datagrams and decodes OSC 1.0 messages and bundles.
##
## Consumes UDP datagrams on a PacketPeerUDP that [method poll] drains without
## blocking (call it from [code]_process[/code]; no threads).  Emits, per datagram, an
## [Array] of messages, each a [Dictionary] [code]{address: String, tags: String,
## args: Array}[/code].  Wire rules: strings are NUL-terminated and padded to 4 bytes,
## numbers are big-endian, a bundle is [code]#bundle\0[/code] + an 8-byte timetag +
## elements prefixed by their int32 size.  A bad datagram is dropped, counted in
## [member errors] and described in [member last_error].

## Bundles nested deeper than this are rejected.
const MAX_DEPTH := 8
## Type tags this reader decodes.
const SUPPORTED_TAGS := "ifsSbhdtcrmTFNI"

## Datagrams received.
var packets: int = 0
## Datagrams that were not valid OSC.
var errors: int = 0
## What was wrong with the last bad datagram.
var last_error: String = ""

var _udp: PacketPeerUDP = PacketPeerUDP.new()
var _error: String = ""
var _data: PackedByteArray = PackedByteArray()


## Listen on [param bind_address]:[param port]; returns OK or the bind error.
func listen(port: int, bind_address: String = "127.0.0.1") -> Error:
	close()
	return _udp.bind(port, bind_address)


## Stop listening.
func close() -> void:
	_udp.close()


## True while bound.
func is_listening() -> bool:
	return _udp.is_bound()


## Drain every waiting datagram; returns one message [Array] per valid datagram.
func poll() -> Array:
	var out: Array = []
	if not _udp.is_bound():
		return out
	while _udp.get_available_packet_count() > 0:
		var packet: PackedByteArray = _udp.get_packet()
		packets += 1
		var messages: Array = parse(packet)
		if _error != "":
			errors += 1
			last_error = _error
			continue
		out.append(messages)
	return out


## Decode one datagram.  Returns its messages in order (nested bundles flattened), or
## an empty [Array] with [method get_parse_error] describing the problem.
func parse(packet: PackedByteArray) -> Array:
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


## The problem found by the last [method parse] call ("" when it succeeded).
func get_parse_error() -> String:
	return _error


func _fail(message: String) -> void:
	if _error == "":
		_error = message


func _element(buf: StreamPeerBuffer, start: int, end: int, out: Array, depth: int) -> void:
	if end - start < 4:
		_fail(
			"OSC element of %d bytes at offset %d is too short (minimum 4)" % [end - start, start]
		)
		return
	var first: int = _data[start]
	if first == 47:  # '/'
		_message(buf, start, end, out)
	elif first == 35:  # '#'
		_bundle(buf, start, end, out, depth)
	else:
		_fail(
			"byte 0x%02x at offset %d starts neither a message ('/') nor a bundle" % [first, start]
		)


func _bundle(buf: StreamPeerBuffer, start: int, end: int, out: Array, depth: int) -> void:
	if depth >= MAX_DEPTH:
		_fail("bundles nested deeper than %d at offset %d" % [MAX_DEPTH, start])
		return
	if end - start < 16:
		_fail(
			(
				"bundle of %d bytes at offset %d is shorter than its 16-byte header"
				% [end - start, start]
			)
		)
		return
	if _data.slice(start, start + 7).get_string_from_ascii() != "#bundle" or _data[start + 7] != 0:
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
			_fail(
				(
					"bundle element size %d at offset %d is invalid (%d bytes left)"
					% [size, pos - 4, end - pos]
				)
			)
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
			tags = _string(cursor, start, end, "type tags").substr(1)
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


func _argument(
	buf: StreamPeerBuffer, tag: String, cursor: Array, start: int, end: int, address: String
) -> Variant:
	if not tag in SUPPORTED_TAGS:
		_fail(
			"message %s: unsupported type tag '%s' (supported: %s)" % [address, tag, SUPPORTED_TAGS]
		)
		return null
	var pos: int = cursor[0]
	var need: int = 8 if tag in "hdt" else (4 if tag in "ifcrmb" else 0)
	if end - pos < need:
		_fail(
			(
				"message %s: argument '%s' at offset %d needs %d bytes, %d left"
				% [address, tag, pos, need, end - pos]
			)
		)
		return null
	cursor[0] = pos + need
	buf.seek(pos)
	var value: Variant = null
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
				_fail(
					(
						"message %s: blob of %d bytes at offset %d exceeds the element"
						% [address, n, pos]
					)
				)
			else:
				value = _data.slice(pos + 4, pos + 4 + n)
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
	var zero: int = _data.find(0, pos)
	if zero < 0 or zero >= end:
		_fail("%s at offset %d has no NUL terminator inside the element" % [what, pos])
		return ""
	var next: int = start + ((zero - start + 4) & ~3)
	if next > end:
		_fail("%s at offset %d is missing its padding" % [what, zero])
		return ""
	cursor[0] = next
	return _data.slice(pos, zero).get_string_from_utf8()
