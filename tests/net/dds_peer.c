/* An independent DDS participant for kinmocap's tests, in C on Eclipse Cyclone DDS's own API, with its own
 * idlc build of src/kinmocap/net/msg/kinmocap_msgs.idl (nothing of kinmocap's C++ is linked): what a user's
 * program on another PC would be.
 *
 *   kinmocap_dds_peer fused RIG SECONDS [DOMAIN]   reads rt/kinmocap/RIG/fused for SECONDS (or until SIGINT /
 *       SIGTERM) and prints
 *       "fused N first F last L gaps G bodies B joint_mm X Y Z"  (N frames; frame indices F..L; G missing in
 *       between; B bodies in the last; the first body's pelvis in the last frame)
 *   kinmocap_dds_peer bad RIG [DOMAIN]             publishes malformed messages on RIG's topics: a body frame
 *       with confidence 9, one of message version 99, a node state whose device metadata is not JSON; prints
 *       "sent 3 bad messages"
 * Loopback only, as kinmocap (the same Cyclone settings: interface lo, no multicast, up to 40 participants).
 * With $KINMOCAP_DDS_PEER_CONFIG naming a file, that file is the Cyclone XML configuration instead: how a
 * test gives the peer a <Security> section (Cyclone's own way to configure DDS Security, not kinmocap's).
 */
#include "kinmocap_msgs.h"

#include <dds/dds.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static const char* kConfig =
    "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>40</MaxAutoParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers>"
    "</Discovery></Domain></CycloneDDS>";

static volatile sig_atomic_t stop_requested = 0;
static void on_signal(int signal_number) {
  (void)signal_number;
  stop_requested = 1;
}

static double now_s(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

static dds_entity_t topic_of(dds_entity_t participant,
                             const dds_topic_descriptor_t* type,
                             const char* rig,
                             const char* name) {
  char full[256];
  snprintf(full, sizeof(full), "rt/kinmocap/%s/%s", rig, name);
  return dds_create_topic(participant, type, full, NULL, NULL);
}

static int read_fused(dds_entity_t participant, const char* rig, double seconds) {
  dds_entity_t topic = topic_of(participant, &kinmocap_msgs_msg_dds__FusedFrame__desc, rig, "fused");
  if (topic < 0) return fprintf(stderr, "topic: %s\n", dds_strretcode(topic)), 1;
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 32);
  dds_entity_t reader = dds_create_reader(participant, topic, qos, NULL);
  dds_delete_qos(qos);
  if (reader < 0) return fprintf(stderr, "reader: %s\n", dds_strretcode(reader)), 1;
  dds_entity_t waitset = dds_create_waitset(participant);
  dds_entity_t condition = dds_create_readcondition(reader, DDS_ANY_STATE);
  dds_waitset_attach(waitset, condition, reader);
  long long count = 0, first = -1, last = -1, gaps = 0;
  unsigned bodies = 0;
  float pelvis[3] = {0, 0, 0};
  const double end = now_s() + seconds;
  while (now_s() < end && !stop_requested) {
    dds_waitset_wait(waitset, NULL, 0, DDS_MSECS(100));
    for (;;) {
      void* samples[16] = {NULL};
      dds_sample_info_t info[16];
      const dds_return_t n = dds_take(reader, samples, info, 16, 16);
      if (n <= 0) break;
      for (dds_return_t i = 0; i < n; ++i) {
        if (!info[i].valid_data) continue;
        const kinmocap_msgs_msg_dds__FusedFrame_* f = (const kinmocap_msgs_msg_dds__FusedFrame_*)samples[i];
        if (f->version != kinmocap_msgs_msg_dds__kVersion) continue;
        if (first < 0) first = f->frame_index;
        if (last >= 0 && f->frame_index > last + 1) gaps += f->frame_index - last - 1;
        last = f->frame_index;
        ++count;
        bodies = f->bodies._length;
        if (bodies > 0) memcpy(pelvis, f->bodies._buffer[0].joints[0].position_mm, sizeof(pelvis));
      }
      dds_return_loan(reader, samples, n);
    }
  }
  printf("fused %lld first %lld last %lld gaps %lld bodies %u joint_mm %.1f %.1f %.1f\n",
         count,
         first,
         last,
         gaps,
         bodies,
         pelvis[0],
         pelvis[1],
         pelvis[2]);
  return 0;
}

static int send_bad(dds_entity_t participant, const char* rig) {
  dds_entity_t frames = topic_of(participant, &kinmocap_msgs_msg_dds__BodyFrame__desc, rig, "body_frames");
  dds_entity_t nodes = topic_of(participant, &kinmocap_msgs_msg_dds__NodeState__desc, rig, "nodes");
  if (frames < 0 || nodes < 0) return fprintf(stderr, "topics failed\n"), 1;
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 64);
  dds_entity_t frame_writer = dds_create_writer(participant, frames, qos, NULL);
  dds_qset_durability(qos, DDS_DURABILITY_TRANSIENT_LOCAL);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
  dds_entity_t node_writer = dds_create_writer(participant, nodes, qos, NULL);
  dds_delete_qos(qos);
  if (frame_writer < 0 || node_writer < 0) return fprintf(stderr, "writers failed\n"), 1;
  /* Wait (up to 10 s) for the server's readers. */
  const double until = now_s() + 10.0;
  for (;;) {
    dds_publication_matched_status_t status;
    dds_get_publication_matched_status(frame_writer, &status);
    if (status.current_count > 0 || now_s() > until) break;
    dds_sleepfor(DDS_MSECS(20));
  }
  static kinmocap_msgs_msg_dds__Body_ body;
  memset(&body, 0, sizeof(body));
  body.id = 1;
  for (int j = 0; j < 32; ++j) body.joints[j].orientation_wxyz[0] = 1.0f;
  body.joints[8].confidence = 9; /* not a k4abt confidence level */
  kinmocap_msgs_msg_dds__BodyFrame_ frame;
  memset(&frame, 0, sizeof(frame));
  frame.version = kinmocap_msgs_msg_dds__kVersion;
  strcpy(frame.node, "peer");
  strcpy(frame.serial, "SIM000000001");
  frame.device_timestamp_us = 1000;
  frame.bodies._length = frame.bodies._maximum = 1;
  frame.bodies._buffer = &body;
  frame.bodies._release = false;
  dds_write(frame_writer, &frame);
  frame.version = 99;
  body.joints[8].confidence = 2;
  dds_write(frame_writer, &frame);
  kinmocap_msgs_msg_dds__NodeDevice_ device;
  memset(&device, 0, sizeof(device));
  strcpy(device.serial, "PEER00000001");
  device.info_json = "this is not JSON";
  kinmocap_msgs_msg_dds__NodeState_ state;
  memset(&state, 0, sizeof(state));
  state.version = kinmocap_msgs_msg_dds__kVersion;
  strcpy(state.node, "peer");
  strcpy(state.state, "waiting");
  state.devices._length = state.devices._maximum = 1;
  state.devices._buffer = &device;
  state.devices._release = false;
  dds_write(node_writer, &state);
  dds_sleepfor(DDS_MSECS(1500)); /* let the reliable writers deliver */
  printf("sent 3 bad messages\n");
  return 0;
}

int main(int argc, char** argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: %s fused RIG SECONDS [DOMAIN] | bad RIG [DOMAIN]\n", argv[0]);
    return 2;
  }
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  const int fused = strcmp(argv[1], "fused") == 0;
  const int domain_arg = fused ? 4 : 3;
  const dds_domainid_t domain_id = argc > domain_arg ? (dds_domainid_t)atoi(argv[domain_arg]) : 0;
  const char* config = kConfig;
  char config_text[16384];
  const char* config_file = getenv("KINMOCAP_DDS_PEER_CONFIG");
  if (config_file != NULL && config_file[0] != '\0') {
    FILE* file = fopen(config_file, "rb");
    if (file == NULL) return fprintf(stderr, "cannot read %s\n", config_file), 1;
    const size_t size = fread(config_text, 1, sizeof(config_text) - 1, file);
    fclose(file);
    config_text[size] = '\0';
    config = config_text;
  }
  dds_entity_t domain = dds_create_domain(domain_id, config);
  if (domain < 0) return fprintf(stderr, "domain: %s\n", dds_strretcode(domain)), 1;
  dds_entity_t participant = dds_create_participant(domain_id, NULL, NULL);
  if (participant < 0) return fprintf(stderr, "participant: %s\n", dds_strretcode(participant)), 1;
  int result = 2;
  if (fused && argc >= 4) {
    result = read_fused(participant, argv[2], atof(argv[3]));
  } else if (strcmp(argv[1], "bad") == 0) {
    result = send_bad(participant, argv[2]);
  } else {
    fprintf(stderr, "unknown mode %s\n", argv[1]);
  }
  dds_delete(domain);
  return result;
}
