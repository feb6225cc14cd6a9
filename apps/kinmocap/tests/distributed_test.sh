#!/usr/bin/env bash
# A rig spread over several PCs, as real processes on this host's loopback: three `kinmocap node` processes
# (each playing one device of one simulated rig on kinmocap's stand-in SDKs, sharing the sync chain through a
# file), one `kinmocap serve`, and an independent DDS participant written in C on Cyclone's own API
# (tests/net/dds_peer.c) reading the fused topic and sending malformed messages. Faults injected: a node killed
# (kill -9) and restarted, a node paused (SIGSTOP) for 5 s, the server killed and restarted. Asserts: the
# server notices a lost node within 1 s (+ margin on this shared, sanitized build), goes on fusing the other
# devices, takes the node back without a restart; the fused output equals the single-process live fusion of
# the same sets (replay, bit for bit); the peer got every fused frame; bad messages are dropped and counted;
# the server's session after kill -9 is intact and a new server picks the running chain up.
# Then a secure rig (DDS Security over loopback, keys by `kinmocap rig-keys`): a node whose certificate is of
# another CA is refused, the secure rig fuses, a reader with the rig's certificate reads the fused topic and
# an open participant reads nothing.
# Usage: distributed_test.sh KINMOCAP DDS_PEER DDS_SECURITY_PLUGIN_DIR
kinmocap="$1"
peer="$2"
source "$(dirname "$0")/cli_lib.sh"
unset KINMOCAP_K4A_LIBRARY KINMOCAP_K4ABT_LIBRARY KINMOCAP_K4A_STANDIN_RIG KINMOCAP_K4A_STANDIN_LOG
unset KINMOCAP_K4A_STANDIN_CHAIN

rig="t$$"
chain="$work/chain"
pids=()
cleanup_processes() {
  for pid in "${pids[@]}"; do kill -CONT "$pid" 2> /dev/null; kill -9 "$pid" 2> /dev/null; done
  wait 2> /dev/null
}
trap 'cleanup_processes; rm -rf "$work"' EXIT

now_us() { python3 -c 'import time; print(int(time.monotonic() * 1e6))'; }
# wait_for FILE PATTERN SECONDS: until the file holds a line matching PATTERN.
wait_for() {
  local file="$1" pattern="$2" seconds="$3" i
  for ((i = 0; i < seconds * 20; i++)); do
    grep -q -- "$pattern" "$file" 2> /dev/null && return 0
    sleep 0.05
  done
  return 1
}
# sql SESSION QUERY: one query on a session, read-only.
sql() {
  python3 - "$1" "$2" << 'PY'
import sqlite3, sys
db = sqlite3.connect("file:" + sys.argv[1] + "?mode=ro&immutable=1", uri=True)
for row in db.execute(sys.argv[2]).fetchall():
    print(" ".join(str(v) for v in row))
PY
}
# start_node NAME DEVICE DURATION [EXTRA...]: a node in the background; its pid in $last_pid.
start_node() {
  local name="$1" device="$2" duration="$3"; shift 3
  "$kinmocap" node --rig "$rig" --name "$name" --simulated-rig two_people --node-devices "$device" \
    --standin-chain "$chain" --duration "$duration" --simulated-length 70 "$@" \
    > "$work/$name.out" 2> "$work/$name.err" &
  last_pid=$!
  pids+=("$last_pid")
}

# 0. The rig's calibration, from a simulated calibration walk of the same rig.
expect_ok "simulate the rig's calibration walk" "$kinmocap" simulate --preset calibration_walk --out "$work/walk"
expect_ok "calibrate it" "$kinmocap" calibrate "$work/walk" --out "$work/rig.json"

# Refusals before anything runs.
expect_error "serve without --calib or --devices" "needs --calib" "$kinmocap" serve --rig "$rig" --out "$work/x.kmsession"
expect_error "a rig name DDS cannot carry" "is not a rig name" \
  "$kinmocap" serve --rig "9-lives" --devices 1 --out "$work/x.kmsession"
expect_error "DDS beyond loopback needs DDS Security" "needs DDS Security" \
  "$kinmocap" serve --rig "$rig" --devices 1 --interface eth0 --out "$work/x.kmsession"
expect_error "a node of nothing" "--node-devices: no device 7" \
  "$kinmocap" node --rig "$rig" --simulated-rig two_people --node-devices 7 --duration 1
expect_error "serve: no nodes" "nodes missing after 2.00 s" \
  "$kinmocap" serve --rig "nobody$$" --devices 3 --wait 2 --out "$work/x.kmsession"
[ ! -e "$work/x.kmsession" ] && pass "a server that never started leaves no session" || fail "x.kmsession left behind"

# 1. Three nodes and a server; the peer reads the fused topic throughout.
"$peer" fused "$rig" 200 > "$work/peer.txt" 2> "$work/peer.err" &
peer_pid=$!
pids+=("$peer_pid")
start_node pc0 0 65; pc0=$last_pid
start_node pc1 1 65; pc1=$last_pid
start_node pc2 2 65; pc2=$last_pid
"$kinmocap" serve --rig "$rig" --calib "$work/rig.json" --out "$work/s1.kmsession" --duration 40 --wait 120 \
  > "$work/s1.out" 2> "$work/s1.err" &
s1=$!
pids+=("$s1")
if wait_for "$work/s1.out" "chain started" 150; then
  pass "the server started the chain: $(grep -o 'chain: .*' "$work/s1.out")"
else
  fail "the chain did not start"; cat "$work/s1.out" "$work/s1.err" "$work"/pc*.err | tail -40
fi
# The start barrier: the subordinates' nodes started their devices before the master's node.
grep -q "subordinates' nodes first" "$work/s1.out" && pass "start barrier: subordinates' nodes first, then the master" \
  || fail "no start barrier in the server's output"
sleep 4
kill_us=$(now_us)
kill -9 "$pc2"
sleep 2.5
restart_us=$(now_us)
start_node pc2 2 55; pc2=$last_pid
# Its DDS is up once it says it waits (after simulating its take): rejoining is measured from there.
wait_for "$work/pc2.out" "waiting for" 60 || fail "the restarted node did not come up"
sleep 3
stop_us=$(now_us)
kill -STOP "$pc1"
sleep 5
cont_us=$(now_us)
kill -CONT "$pc1"
"$peer" bad "$rig" > "$work/bad.txt" 2>&1 || fail "the peer could not send its bad messages"
if wait "$s1"; then pass "serve ran its 40 s with the faults"; else fail "serve failed (exit $?)"; cat "$work/s1.out" "$work/s1.err"; fi
cat "$work/s1.out" | sed -n '/serve ended/,$p'

# Lost within the lease (0.5 s) plus the announcement; measured from the kill / the stop.
lost2=$(sql "$work/s1.kmsession" "SELECT host_timestamp_us FROM events WHERE device_index = 2 AND kind = 'lost' ORDER BY event_index LIMIT 1")
lost1=$(sql "$work/s1.kmsession" "SELECT host_timestamp_us FROM events WHERE device_index = 1 AND kind = 'lost' AND host_timestamp_us > $stop_us ORDER BY event_index LIMIT 1")
back2=$(sql "$work/s1.kmsession" "SELECT host_timestamp_us FROM events WHERE device_index = 2 AND kind = 'rejoined' ORDER BY event_index LIMIT 1")
back1=$(sql "$work/s1.kmsession" "SELECT host_timestamp_us FROM events WHERE device_index = 1 AND kind = 'rejoined' AND host_timestamp_us > $cont_us ORDER BY event_index LIMIT 1")
detect_kill_ms=$(( (lost2 - kill_us) / 1000 ))
detect_stop_ms=$(( (lost1 - stop_us) / 1000 ))
echo "# detection: kill -9 -> lost ${detect_kill_ms} ms, SIGSTOP -> lost ${detect_stop_ms} ms"
[ -n "$lost2" ] && [ "$detect_kill_ms" -le 1500 ] && pass "node killed: lost after ${detect_kill_ms} ms (<= 1.5 s)" \
  || fail "node killed: lost event '${lost2}' ${detect_kill_ms} ms after the kill"
[ -n "$lost1" ] && [ "$detect_stop_ms" -le 1500 ] && pass "node paused: lost after ${detect_stop_ms} ms (<= 1.5 s)" \
  || fail "node paused: lost event '${lost1}' ${detect_stop_ms} ms after SIGSTOP"
# Rejoined: the restarted node's first frame in the session after its DDS was up (its "waiting" line).
first2=$(sql "$work/s1.kmsession" "SELECT MIN(host_timestamp_us) FROM frames WHERE device_index = 2 AND host_timestamp_us > $restart_us")
rejoin_ms=$(( (${first2:-0} - ${back2:-0}) / 1000 ))
echo "# rejoin: the restarted node announced -> its frames in the server's session ${rejoin_ms} ms"
[ -n "$back2" ] && [ -n "$first2" ] && [ "$first2" != "None" ] && [ "$rejoin_ms" -le 4000 ] \
  && pass "the restarted node rejoined: its frames ${rejoin_ms} ms after it announced itself (<= 4 s here)" \
  || fail "the restarted node did not rejoin (event '$back2', first frame '$first2', ${rejoin_ms} ms)"
# Its capture indices start at 0 again; the session's sequence of the device goes on increasing.
dups=$(sql "$work/s1.kmsession" "SELECT COUNT(*) - COUNT(DISTINCT sequence) FROM frames WHERE device_index = 2")
[ "$dups" = "0" ] && pass "the restarted device's frames keep unique, increasing sequences" || fail "$dups duplicate sequences of device 2"
[ -n "$back1" ] && pass "the paused node came back $(( (back1 - cont_us) / 1000 )) ms after SIGCONT" \
  || fail "the paused node did not come back"
# The other devices went on: sets without device 2 while it was away.
without2=$(sql "$work/s1.kmsession" "SELECT COUNT(*) FROM sets WHERE host_timestamp_us > $kill_us + 1000000 AND host_timestamp_us < $restart_us")
fused_during=$(sql "$work/s1.kmsession" "SELECT COUNT(*) FROM fused f JOIN sets s USING (set_index) WHERE s.host_timestamp_us > $kill_us + 1000000 AND s.host_timestamp_us < $restart_us AND (f.devices_present & 4) = 0")
[ "$fused_during" -ge 20 ] && pass "fused the other devices while node pc2 was away ($fused_during frames of $without2 sets)" \
  || fail "while pc2 was away: $fused_during fused frames without it ($without2 sets)"

# The distributed output equals the single-process live fusion of the same sets.
expect_ok "replay the distributed session" "$kinmocap" replay "$work/s1.kmsession" --out "$work/r1"
grep -Eq "live output: ([0-9]+) of \1 " "$work/out.txt" && ! grep -q DIFFERENT "$work/out.txt" \
  && pass "replay = the server's live output: $(grep -o 'live output: .*' "$work/out.txt")" \
  || { fail "replay differs from the live output"; cat "$work/out.txt"; }

# The independent peer: every fused frame the server published, in order.
sleep 1
kill -INT "$peer_pid"
wait "$peer_pid" 2> /dev/null
sent=$(grep -Eo "dds rt/kinmocap/$rig/fused: [0-9]+ frames sent" "$work/s1.out" | grep -Eo '[0-9]+ frames' | grep -Eo '[0-9]+')
read -r _ got _ first _ last _ gaps _ < "$work/peer.txt"
[ -n "$sent" ] && [ "$got" = "$sent" ] && [ "$gaps" = "0" ] && pass "the C peer read all $got fused frames in order" \
  || { fail "the C peer: '$(cat "$work/peer.txt")' vs $sent sent"; cat "$work/peer.err"; }
grep -q "bodies 2" "$work/peer.txt" && pass "the peer's last frame holds the two people" || fail "peer: $(cat "$work/peer.txt")"
grep -Eq "[0-9]+ bad DDS messages dropped" "$work/s1.out" && pass "bad messages dropped and counted: $(grep -Eo '[0-9]+ bad DDS messages dropped' "$work/s1.out")" \
  || fail "no bad messages counted"
grep -q "dropped a bad DDS message: .*confidence 9 not in 0..3" <(sql "$work/s1.kmsession" "SELECT text FROM events") \
  && pass "the bad message is an event naming its field" || fail "no event for the bad message"

# 2. The server killed and restarted; the nodes keep publishing.
"$kinmocap" serve --rig "$rig" --calib "$work/rig.json" --out "$work/s2.kmsession" --wait 30 > "$work/s2.out" 2> "$work/s2.err" &
s2=$!
pids+=("$s2")
wait_for "$work/s2.out" "serving 3 devices" 60 || fail "the second server did not start"
sleep 3
kill -9 "$s2"
wait "$s2" 2> /dev/null
expect_ok "the killed server's session reads" "$kinmocap" info "$work/s2.kmsession"
grep -q "fused" "$work/out.txt" && pass "its session is intact: $(grep -m1 -E 'fused' "$work/out.txt")" || { fail "info of the killed server's session"; cat "$work/out.txt"; }
start3_us=$(now_us)
"$kinmocap" serve --rig "$rig" --calib "$work/rig.json" --out "$work/s3.kmsession" --duration 4 --wait 30 > "$work/s3.out" 2> "$work/s3.err"
rc=$?
[ "$rc" -eq 0 ] && pass "a restarted server joins the running chain" || { fail "restarted server (exit $rc)"; cat "$work/s3.out" "$work/s3.err"; }
grep -q "already running" "$work/s3.out" && pass "it did not start the chain again" || fail "the restarted server restarted the chain"
first3=$(sql "$work/s3.kmsession" "SELECT MIN(s.host_timestamp_us) FROM fused f JOIN sets s USING (set_index)")
echo "# server restart -> first fused set: $(( (first3 - start3_us) / 1000 )) ms"
[ -n "$first3" ] && [ $(( first3 - start3_us )) -le 10000000 ] && pass "fused output $(( (first3 - start3_us) / 1000 )) ms after the server's start (<= 10 s here)" \
  || fail "no fused output from the restarted server"

# The nodes published all along, and stop cleanly on SIGINT.
for pid in "$pc0" "$pc1" "$pc2"; do kill -INT "$pid" 2> /dev/null; done
for name in pc0 pc1; do
  wait_for "$work/$name.out" "node ended" 30 && pass "$name stopped on Ctrl-C: $(grep -Eo '[0-9]+ body frames' "$work/$name.out")" \
    || { fail "$name did not end"; tail -5 "$work/$name.out" "$work/$name.err"; }
done
wait "$pc0" "$pc1" "$pc2" 2> /dev/null

# 3. A secure rig (DDS Security over loopback): the rig's keys; a node whose certificate is of another CA is
# refused; the secure nodes and server fuse; a reader with the rig's certificate gets the fused frames, an
# open participant nothing.
rig="s$$"
chain="$work/secure.chain"
keys="$work/keys"
expect_ok "rig-keys makes the rig's keys" "$kinmocap" rig-keys --rig "$rig" --out "$keys" --nodes pc0,pc1,pc2 --readers viewer
modes="$(stat -c %a "$keys/pc1/identity.key" "$keys/ca/identity_ca.key" "$keys/ca/permissions_ca.key" "$keys/pc1" | tr '\n' ' ')"
[ "$modes" = "600 600 600 700 " ] && pass "private keys 0600 in 0700 folders" || fail "key modes: $modes"
openssl verify -CAfile "$keys/identity_ca.pem" "$keys/pc1/identity.pem" > /dev/null 2>&1 \
  && pass "openssl verifies pc1's certificate against the rig's identity CA" || fail "openssl verify"
openssl smime -verify -in "$keys/pc1/permissions.p7s" -CAfile "$keys/permissions_ca.pem" -text 2> /dev/null \
  | grep -q "<topic>rt/kinmocap/$rig/body_frames</topic>" \
  && pass "openssl verifies pc1's signed permissions (its topics)" || fail "openssl smime -verify of the permissions"
expect_error "rig-keys never replaces keys" "never replaces keys" \
  "$kinmocap" rig-keys --rig "$rig" --out "$keys" --nodes pc0
expect_ok "keys of another CA" "$kinmocap" rig-keys --rig "$rig" --out "$work/other-keys" --nodes pc1
expect_error "--secure needs --keys" "needs --keys" \
  "$kinmocap" serve --rig "$rig" --devices 1 --secure --out "$work/x.kmsession"
expect_error "keys of another rig" "not of rig 'other'" \
  "$kinmocap" serve --rig other --devices 1 --keys "$keys" --out "$work/x.kmsession"
expect_error "an identity the keys do not hold" "is missing" \
  "$kinmocap" serve --rig "$rig" --devices 1 --keys "$keys" --identity pc9 --out "$work/x.kmsession"

start_node pc0 0 40 --keys "$keys"; pc0=$last_pid
start_node pc1 1 40 --keys "$work/other-keys"; bad1=$last_pid
start_node pc2 2 40 --keys "$keys"; pc2=$last_pid
wait_for "$work/pc1.out" "waiting for" 60 || fail "the node with the other CA's keys did not come up"
"$kinmocap" serve --rig "$rig" --keys "$keys" --calib "$work/rig.json" --out "$work/x.kmsession" --wait 8 \
  > "$work/x.out" 2> "$work/x.err"
rc=$?
[ "$rc" -ne 0 ] && grep -q "nodes missing after .*SIM000000001" "$work/x.err" \
  && ! grep -o "nodes here: [^;]*" "$work/x.err" | grep -q pc1 \
  && pass "a node whose certificate is not of the rig's CA is refused: $(grep -o 'nodes missing.*nodes here: [^;]*' "$work/x.err")" \
  || { fail "the node of another CA was not refused (exit $rc)"; cat "$work/x.out" "$work/x.err"; }
kill -9 "$bad1"; wait "$bad1" 2> /dev/null
start_node pc1 1 40 --keys "$keys"; pc1=$last_pid
cat > "$work/peer-secure.xml" << XML
<CycloneDDS><Domain Id="any"><General><Interfaces><NetworkInterface name="lo"/></Interfaces>
<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>
<MaxAutoParticipantIndex>40</MaxAutoParticipantIndex><Peers><Peer address="127.0.0.1"/></Peers></Discovery>
<Security><Authentication>
<Library path="$3/libdds_security_auth.so" initFunction="init_authentication" finalizeFunction="finalize_authentication"/>
<IdentityCA>file:$keys/identity_ca.pem</IdentityCA><IdentityCertificate>file:$keys/viewer/identity.pem</IdentityCertificate>
<PrivateKey>file:$keys/viewer/identity.key</PrivateKey></Authentication><AccessControl>
<Library path="$3/libdds_security_ac.so" initFunction="init_access_control" finalizeFunction="finalize_access_control"/>
<PermissionsCA>file:$keys/permissions_ca.pem</PermissionsCA><Governance>file:$keys/governance.p7s</Governance>
<Permissions>file:$keys/viewer/permissions.p7s</Permissions></AccessControl><Cryptographic>
<Library path="$3/libdds_security_crypto.so" initFunction="init_crypto" finalizeFunction="finalize_crypto"/>
</Cryptographic></Security></Domain></CycloneDDS>
XML
KINMOCAP_DDS_PEER_CONFIG="$work/peer-secure.xml" "$peer" fused "$rig" 200 > "$work/speer.txt" 2> "$work/speer.err" &
speer=$!
"$peer" fused "$rig" 200 > "$work/opeer.txt" 2> "$work/opeer.err" &
opeer=$!
pids+=("$speer" "$opeer")
"$kinmocap" serve --rig "$rig" --keys "$keys" --calib "$work/rig.json" --out "$work/secure.kmsession" --duration 6 \
  --wait 60 > "$work/secure.out" 2> "$work/secure.err"
rc=$?
[ "$rc" -eq 0 ] && grep -q "DDS Security as 'server'" "$work/secure.out" \
  && pass "a secure rig fused: $(grep -Eo '[0-9]+ fused frames' "$work/secure.out")" \
  || { fail "the secure server (exit $rc)"; cat "$work/secure.out" "$work/secure.err" | tail -20; }
sleep 1
kill -INT "$speer" "$opeer"
wait "$speer" "$opeer" 2> /dev/null
sent=$(grep -Eo "dds rt/kinmocap/$rig/fused: [0-9]+ frames sent" "$work/secure.out" | grep -Eo '[0-9]+ frames' | grep -Eo '[0-9]+')
# The fused topic is volatile: a reader gets the frames from its match on, which the security handshake
# delays by a few hundred ms; from there, every frame in order.
read -r _ got _ first _ last _ gaps _ < "$work/speer.txt"
[ -n "$sent" ] && [ "${got:-0}" -ge $(( sent - 30 )) ] && [ "$last" = "$(( sent - 1 ))" ] && [ "$gaps" = "0" ] \
  && pass "a reader with the rig's certificate (Cyclone's XML <Security>) read $got of $sent fused frames, every one from its match on (frame $first)" \
  || { fail "the secure peer: '$(cat "$work/speer.txt")' vs ${sent:-?} sent"; tail -5 "$work/speer.err"; }
read -r _ ogot _ < "$work/opeer.txt"
[ "$ogot" = "0" ] && pass "an open participant read nothing of the secure rig" || fail "the open peer: '$(cat "$work/opeer.txt")'"
for pid in "$pc0" "$pc1" "$pc2"; do kill -INT "$pid" 2> /dev/null; done
finish
