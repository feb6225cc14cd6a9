#!/usr/bin/env python3
"""The ROS 2 messages of src/kinmocap/net/msg/ros2/kinmocap_msgs say field for field what the DDS IDL
(src/kinmocap/net/msg/kinmocap_msgs.idl) says, as ROS 2 maps .msg types onto IDL (rosidl: float32 = float,
bool = boolean, string<=N = string<N>, T[<=N] = sequence<T_, N>, T[N] = T_ x[N], message Foo = struct Foo_ in
module kinmocap_msgs::msg::dds_). Usage: ros2_msgs_test.py SOURCE_DIR"""
import os
import re
import sys

root = sys.argv[1]
idl = open(os.path.join(root, "src/kinmocap/net/msg/kinmocap_msgs.idl")).read()
idl = re.sub(r"//[^\n]*", "", idl)
structs = {}
for name, body in re.findall(r"struct\s+(\w+)_\s*\{(.*?)\};", idl, re.S):
    fields = []
    for line in body.split(";"):
        line = line.strip().replace("@key", "").strip()
        if not line:
            continue
        m = re.match(r"sequence<\s*(\w+?)(_?)\s*,\s*(\d+)\s*>\s+(\w+)$", line)
        if m:
            t = m.group(1) if m.group(2) else {"float": "float32"}.get(m.group(1), m.group(1))
            fields.append((m.group(4), "%s[<=%s]" % (t, m.group(3))))
            continue
        m = re.match(r"(\w+)(?:<(\d+)>)?\s+(\w+)(?:\[(\d+)\])?$", line)
        if not m:
            print("not ok - cannot read IDL field '%s' of %s_" % (line, name))
            sys.exit(1)
        t, bound, field, size = m.groups()
        t = {"float": "float32", "double": "float64", "boolean": "bool"}.get(t, t)
        if t.endswith("_"):
            t = t[:-1]
        if t == "string" and bound:
            t = "string<=%s" % bound
        if size:
            t = "%s[%s]" % (t, size)
        fields.append((field, t))
    structs[name] = fields

msg_dir = os.path.join(root, "src/kinmocap/net/msg/ros2/kinmocap_msgs/msg")
messages = {}
for file in sorted(os.listdir(msg_dir)):
    fields = []
    for line in open(os.path.join(msg_dir, file)):
        line = line.split("#")[0].strip()
        if line:
            t, field = line.split()[:2]
            fields.append((field, t))
    messages[file[:-4]] = fields

failures = 0
for name in sorted(set(structs) | set(messages)):
    if name not in messages:
        print("not ok - IDL struct %s_ has no %s.msg" % (name, name)); failures += 1
    elif name not in structs:
        print("not ok - %s.msg has no IDL struct %s_" % (name, name)); failures += 1
    elif structs[name] != messages[name]:
        print("not ok - %s: IDL %s != msg %s" % (name, structs[name], messages[name])); failures += 1
    else:
        print("ok - %s: %d fields" % (name, len(structs[name])))
print("%d messages, %d differ" % (len(structs), failures))
sys.exit(1 if failures else 0)
