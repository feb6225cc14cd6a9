// File: rig_keys.h
// -----------------------------------------------------------------------------
// The keys of a secure rig: what `kinmocap rig-keys` makes and what a secure
// participant (DdsOptions::secure) loads. DDS Security 1.1 (OMG formal/18-04-01)
// with its builtin plugins as Eclipse Cyclone DDS ships them
// (libdds_security_auth / _ac / _crypto):
//   DDS:Auth:PKI-DH          each participant proves its identity with an X.509
//                            certificate signed by the rig's identity CA
//                            (ECDSA P-256, SHA-256), and agrees session keys (ECDH);
//   DDS:Access:Permissions   a governance document (what is protected) and one
//                            permissions document per identity (which topics it
//                            may publish and subscribe), both S/MIME-signed by the
//                            rig's permissions CA;
//   DDS:Crypto:AES-GCM-GMAC  payloads encrypted (AES-GCM), discovery and
//                            liveliness encrypted, submessages signed (GMAC).
//
// Two CAs, not one: with a single CA a node could sign a permissions document of
// its own with its identity key (ros2/sros2#282); the permissions CA signs only
// documents. Private keys are ECDSA P-256, unencrypted PKCS#8 PEM (a capture node
// starts unattended), mode 0600.
//
// The folder rig-keys writes (docs/live.md "Certificates"):
//   identity_ca.pem  permissions_ca.pem  governance.p7s   public: on every PC of the rig
//   <identity>/identity.pem identity.key permissions.p7s  that participant's PC only
//   ca/identity_ca.key  ca/permissions_ca.key             the CAs' keys: keep them off the rig's PCs
//   rig-keys.json                                         what was made: rig, identities, roles, expiry
//
// Roles and their topics (rt/kinmocap/<rig>/..., every other topic denied):
//   node    publishes nodes, body_frames, imu, health;  subscribes control, clock
//   server  publishes control, clock, fused;            subscribes nodes, body_frames, imu, health
//   reader  subscribes fused (a viewer, a ROS 2 bridge, a test's peer)
//
// Example:
//   RigKeysOptions options;  options.rig = "lab";  options.nodes = {"pc1", "pc2"};
//   KINMOCAP_ASSIGN_OR_RETURN(std::vector<RigKeyFile> files, MakeRigKeys(options, std::time(nullptr)));
#pragma once

#include "kinmocap/util/status.h"

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

enum class RigRole { kNode, kServer, kReader };
std::string_view RigRoleName(RigRole role);  // "node", "server", "reader"

struct RigKeysOptions {
  std::string rig;                   // the rig's name (DdsOptions::rig)
  std::vector<std::string> nodes;    // capture nodes' identities (`kinmocap node --name`): at least one
  std::string server = "server";     // the fusion server's identity
  std::vector<std::string> readers;  // read-only identities (the fused topic)
  int ca_days = 3650;                // the CAs' validity, days: 1..36500
  int identity_days = 365;           // identities' certificates and permissions, days: 1..ca_days

  void Check() const;  // throws std::invalid_argument naming the field
};

// An identity's name: 1..64 characters of [A-Za-z0-9_.-], not starting with '.', not one of the keys
// folder's own entries (ca, identity_ca.pem, permissions_ca.pem, governance.p7s, rig-keys.json).
bool ValidIdentityName(std::string_view name);

struct RigKeyFile {
  std::string path;  // relative to the keys folder, '/'-separated
  std::string contents;
  bool secret = false;  // a private key: mode 0600, in a 0700 folder
};

// Every file of the folder above, made now (`now_unix_s`; certificates are valid from one hour before it,
// for clocks of the rig's PCs a little behind). Errors: bad options, OpenSSL's errors (named).
StatusOr<std::vector<RigKeyFile>> MakeRigKeys(const RigKeysOptions& options, std::int64_t now_unix_s);

// The topics (names under rt/kinmocap/<rig>/) a role publishes / subscribes.
std::vector<std::string> RigRoleTopics(RigRole role, bool publish);

// The governance document (unsigned): every domain, unauthenticated participants refused, join access
// control on, discovery and liveliness encrypted, every topic access-controlled with encrypted data and
// signed metadata.
std::string RigGovernanceXml();

// The permissions document (unsigned) of one identity: its certificate's subject (RFC 2253), validity
// (UTC), and its role's topics of `rig`, in every domain; everything else denied.
std::string RigPermissionsXml(std::string_view rig,
                              std::string_view identity,
                              RigRole role,
                              std::string_view subject,
                              std::int64_t not_before_unix_s,
                              std::int64_t not_after_unix_s);

// Where a participant finds its files in a keys folder (the layout above).
struct RigSecurityFiles {
  std::filesystem::path identity_ca, permissions_ca, governance;
  std::filesystem::path identity_certificate, private_key, permissions;
};
RigSecurityFiles RigSecurityFilesOf(const std::filesystem::path& keys, std::string_view identity);

// Before a participant uses them: every file is there and readable, the certificate is of `rig` and
// `identity`, signed by the identity CA, and valid at `now_unix_s`. Errors name the file and the fix, e.g.
// "keys/pc1/identity.pem: the certificate of 'pc1' expired on 2027-12-25 (make new keys: kinmocap
// rig-keys)".
Status CheckRigSecurityFiles(const RigSecurityFiles& files,
                             std::string_view rig,
                             std::string_view identity,
                             std::int64_t now_unix_s);

}  // namespace kinmocap
