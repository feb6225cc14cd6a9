// The keys of a secure rig (net/rig_keys.h), checked with OpenSSL itself (chains, S/MIME signatures), and
// used by secure DDS participants in one process: a node and the server of the rig's keys talk; a node whose
// certificate is of another CA is never matched; an identity cannot use a topic its role does not grant;
// expired, foreign and misnamed keys are refused before DDS starts.
#include "kinmocap/net/rig_keys.h"

#include "kinmocap/net/node_link.h"
#include "kinmocap/net/server_link.h"

#include <chrono>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <gtest/gtest.h>
#include <map>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/x509.h>
#include <string>
#include <thread>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

constexpr std::int64_t kDay = 86400;

std::map<std::string, RigKeyFile> ByPath(const std::vector<RigKeyFile>& files) {
  std::map<std::string, RigKeyFile> by_path;
  for (const RigKeyFile& file : files) by_path[file.path] = file;
  return by_path;
}

X509* ReadCert(const std::string& pem) {
  BIO* in = BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size()));
  X509* cert = PEM_read_bio_X509(in, nullptr, nullptr, nullptr);
  BIO_free(in);
  return cert;
}

// Whether `cert_pem` chains to `ca_pem` (OpenSSL's own verification).
bool Chains(const std::string& cert_pem, const std::string& ca_pem) {
  X509* cert = ReadCert(cert_pem);
  X509* ca = ReadCert(ca_pem);
  X509_STORE* store = X509_STORE_new();
  X509_STORE_add_cert(store, ca);
  X509_STORE_CTX* context = X509_STORE_CTX_new();
  X509_STORE_CTX_init(context, store, cert, nullptr);
  const bool ok = X509_verify_cert(context) == 1;
  X509_STORE_CTX_free(context);
  X509_STORE_free(store);
  X509_free(ca);
  X509_free(cert);
  ERR_clear_error();
  return ok;
}

// The S/MIME document's content when its signature verifies against `ca_pem`; empty otherwise.
std::string VerifiedContent(const std::string& smime, const std::string& ca_pem) {
  BIO* in = BIO_new_mem_buf(smime.data(), static_cast<int>(smime.size()));
  BIO* content = nullptr;
  PKCS7* signature = SMIME_read_PKCS7(in, &content);
  X509* ca = ReadCert(ca_pem);
  X509_STORE* store = X509_STORE_new();
  X509_STORE_add_cert(store, ca);
  BIO* out = BIO_new(BIO_s_mem());
  std::string text;
  if (signature != nullptr && PKCS7_verify(signature, nullptr, store, content, out, PKCS7_TEXT) == 1) {
    char* data = nullptr;
    const long size = BIO_get_mem_data(out, &data);
    text.assign(data, static_cast<std::size_t>(size));
  }
  BIO_free(out);
  X509_STORE_free(store);
  X509_free(ca);
  PKCS7_free(signature);
  BIO_free(content);
  BIO_free(in);
  ERR_clear_error();
  return text;
}

RigKeysOptions Options(const std::string& rig) {
  RigKeysOptions options;
  options.rig = rig;
  options.nodes = {"pc1", "pc2"};
  options.readers = {"viewer"};
  return options;
}

TEST(RigKeysTest, OptionsAreChecked) {
  RigKeysOptions options = Options("lab");
  EXPECT_NO_THROW(options.Check());
  options.nodes = {};
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options.nodes = {"pc1", "pc1"};
  EXPECT_THROW(options.Check(), std::invalid_argument);  // twice
  options.nodes = {"server"};
  EXPECT_THROW(options.Check(), std::invalid_argument);  // the server's name
  for (const char* bad : {"../x", ".hidden", "ca", "rig-keys.json", "governance.p7s", "a b", ""}) {
    options.nodes = {bad};
    EXPECT_THROW(options.Check(), std::invalid_argument) << bad;
  }
  options = Options("9lab");
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = Options("lab");
  options.identity_days = options.ca_days + 1;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

TEST(RigKeysTest, CertificatesChainToTheirCaAndDocumentsAreSignedByTheOther) {
  const std::int64_t now = std::time(nullptr);
  StatusOr<std::vector<RigKeyFile>> made = MakeRigKeys(Options("lab"), now);
  ASSERT_TRUE(made.ok()) << made.status().message();
  std::map<std::string, RigKeyFile> files = ByPath(*made);
  for (const char* path : {"identity_ca.pem",
                           "permissions_ca.pem",
                           "governance.p7s",
                           "ca/identity_ca.key",
                           "ca/permissions_ca.key",
                           "rig-keys.json",
                           "pc1/identity.pem",
                           "pc1/identity.key",
                           "pc1/permissions.p7s",
                           "pc2/identity.pem",
                           "server/identity.pem",
                           "viewer/permissions.p7s"}) {
    ASSERT_EQ(files.count(path), 1u) << path;
  }
  for (const auto& [path, file] : files) {
    EXPECT_EQ(file.secret, path.size() > 4 && path.substr(path.size() - 4) == ".key") << path;
  }
  const std::string& identity_ca = files["identity_ca.pem"].contents;
  const std::string& permissions_ca = files["permissions_ca.pem"].contents;
  for (const char* name : {"pc1", "pc2", "server", "viewer"}) {
    const std::string cert = files[std::string(name) + "/identity.pem"].contents;
    EXPECT_TRUE(Chains(cert, identity_ca)) << name;
    EXPECT_FALSE(Chains(cert, permissions_ca)) << name;  // two CAs: the permissions CA signs no identity
    const std::string permissions = files[std::string(name) + "/permissions.p7s"].contents;
    EXPECT_NE(VerifiedContent(permissions, permissions_ca).find("<grant name=\"" + std::string(name) + "\">"),
              std::string::npos)
        << name;
    EXPECT_TRUE(VerifiedContent(permissions, identity_ca).empty()) << name;
  }
  const std::string governance = VerifiedContent(files["governance.p7s"].contents, permissions_ca);
  EXPECT_NE(governance.find("<allow_unauthenticated_participants>false"), std::string::npos);
  EXPECT_NE(governance.find("<data_protection_kind>ENCRYPT"), std::string::npos);
  // A document changed after signing does not verify.
  std::string tampered = files["pc1/permissions.p7s"].contents;
  const std::size_t at = tampered.find("rt/kinmocap/lab/body_frames");
  ASSERT_NE(at, std::string::npos);
  tampered.replace(at, 27, "rt/kinmocap/lab/fused______");
  EXPECT_TRUE(VerifiedContent(tampered, permissions_ca).empty());
}

TEST(RigKeysTest, PermissionsGrantTheRolesTopicsOnly) {
  const std::string node =
      RigPermissionsXml("lab", "pc1", RigRole::kNode, "CN=pc1,O=kinmocap rig lab", 0, kDay);
  EXPECT_NE(node.find("<subject_name>CN=pc1,O=kinmocap rig lab</subject_name>"), std::string::npos);
  EXPECT_NE(node.find("<not_before>1970-01-01T00:00:00</not_before><not_after>1970-01-02T00:00:00"),
            std::string::npos);
  const std::size_t publish = node.find("<publish>"), subscribe = node.find("<subscribe>");
  ASSERT_NE(publish, std::string::npos);
  ASSERT_NE(subscribe, std::string::npos);
  const std::string published = node.substr(publish, subscribe - publish);
  for (const char* topic : {"nodes", "body_frames", "imu", "health"}) {
    EXPECT_NE(published.find("<topic>rt/kinmocap/lab/" + std::string(topic) + "</topic>"), std::string::npos);
  }
  EXPECT_EQ(published.find("fused"), std::string::npos);
  EXPECT_EQ(published.find("control"), std::string::npos);
  EXPECT_NE(node.find("<default>DENY</default>"), std::string::npos);
  const std::string reader = RigPermissionsXml("lab", "viewer", RigRole::kReader, "CN=viewer", 0, kDay);
  EXPECT_EQ(reader.find("<publish>"), std::string::npos);
  EXPECT_NE(reader.find("<subscribe><topics><topic>rt/kinmocap/lab/fused</topic></topics>"),
            std::string::npos);
  EXPECT_EQ(RigRoleTopics(RigRole::kServer, true), (std::vector<std::string>{"control", "clock", "fused"}));
  EXPECT_EQ(RigRoleTopics(RigRole::kNode, true), RigRoleTopics(RigRole::kServer, false));
}

// A keys folder on disk (as `kinmocap rig-keys` writes it), removed at the end.
class KeysFolder {
 public:
  KeysFolder(const RigKeysOptions& options, std::int64_t now, const std::string& name) {
    path_ = fs::temp_directory_path() / ("kinmocap-rig-keys-" + std::to_string(::getpid()) + "-" + name);
    fs::remove_all(path_);
    StatusOr<std::vector<RigKeyFile>> made = MakeRigKeys(options, now);
    if (!made.ok()) throw std::runtime_error(made.status().message());
    for (const RigKeyFile& file : *made) {
      fs::create_directories((path_ / file.path).parent_path());
      std::ofstream(path_ / file.path, std::ios::binary) << file.contents;
    }
  }
  ~KeysFolder() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

TEST(RigKeysTest, FilesAreCheckedBeforeUse) {
  const std::int64_t now = std::time(nullptr);
  const KeysFolder keys(Options("lab"), now, "check");
  const KeysFolder other(Options("lab"), now, "other");
  const RigSecurityFiles pc1 = RigSecurityFilesOf(keys.path(), "pc1");
  EXPECT_EQ(pc1.identity_certificate, keys.path() / "pc1" / "identity.pem");
  EXPECT_EQ(pc1.governance, keys.path() / "governance.p7s");
  EXPECT_TRUE(CheckRigSecurityFiles(pc1, "lab", "pc1", now).ok());
  const auto message = [](const Status& status) {
    return status.ok() ? std::string("ok") : status.message();
  };
  EXPECT_NE(message(CheckRigSecurityFiles(pc1, "studio", "pc1", now)).find("not of rig 'studio'"),
            std::string::npos);
  EXPECT_NE(message(CheckRigSecurityFiles(pc1, "lab", "pc2", now)).find("is of 'pc1', not of 'pc2'"),
            std::string::npos);
  EXPECT_NE(message(CheckRigSecurityFiles(pc1, "lab", "pc1", now + 400 * kDay)).find("expired on"),
            std::string::npos);
  EXPECT_NE(message(CheckRigSecurityFiles(pc1, "lab", "pc1", now - 2 * kDay)).find("is valid only from"),
            std::string::npos);
  EXPECT_NE(message(CheckRigSecurityFiles(RigSecurityFilesOf(keys.path(), "pc9"), "lab", "pc9", now))
                .find("pc9/identity.pem: the certificate of 'pc9' is missing"),
            std::string::npos);
  // Another CA's certificate in this rig's folder.
  RigSecurityFiles foreign = pc1;
  foreign.identity_certificate = other.path() / "pc1" / "identity.pem";
  EXPECT_NE(message(CheckRigSecurityFiles(foreign, "lab", "pc1", now)).find("is not signed by this rig's"),
            std::string::npos);
}

DdsOptions SecureOptions(const std::string& rig, const fs::path& keys, const std::string& identity) {
  DdsOptions options;
  options.rig = rig;
  options.secure = true;
  options.keys = keys.string();
  options.identity = identity;
  return options;
}

// A node's and the server's secure participants talking, a node of another CA or an open one refused, are
// separate processes: apps/kinmocap/tests/distributed_test.sh. In one process each identity has its own
// domain (Cyclone DDS applies one participant's permissions to a domain's entities in a process).
TEST(RigKeysTest, EachIdentityMayUseItsRolesTopicsOnly) {
  const std::int64_t now = std::time(nullptr);
  const std::string rig = "sec" + std::to_string(::getpid());
  const KeysFolder keys(Options(rig), now, "dds");
  DdsOptions node_options = SecureOptions(rig, keys.path(), "pc1");
  node_options.domain_id = 11;
  StatusOr<std::unique_ptr<NodeLink>> node = NodeLink::Create(node_options, "pc1");
  ASSERT_TRUE(node.ok()) << node.status().message();
  NodeState state;
  state.state = "waiting";
  EXPECT_TRUE((*node)->PublishState(state).ok());

  DdsOptions server_options = SecureOptions(rig, keys.path(), "server");
  server_options.domain_id = 12;
  StatusOr<std::unique_ptr<ServerLink>> server = ServerLink::Create(server_options);
  ASSERT_TRUE(server.ok()) << server.status().message();
  EXPECT_TRUE((*server)->secure());
  EXPECT_TRUE((*server)->PublishClockProbe().ok());

  // A reader's identity may not publish a node's topics, nor a node's the server's: access control refuses.
  DdsOptions reader_options = SecureOptions(rig, keys.path(), "viewer");
  reader_options.domain_id = 13;
  StatusOr<std::unique_ptr<NodeLink>> reader_as_node = NodeLink::Create(reader_options, "viewer");
  ASSERT_FALSE(reader_as_node.ok());
  EXPECT_NE(reader_as_node.status().message().find("Not Allowed By Security"), std::string::npos)
      << reader_as_node.status().message();
  DdsOptions node_as_server = SecureOptions(rig, keys.path(), "pc2");
  node_as_server.domain_id = 14;
  EXPECT_FALSE(ServerLink::Create(node_as_server).ok());

  // A second identity in a domain this process already uses: refused with the reason, not half made.
  DdsOptions second = SecureOptions(rig, keys.path(), "pc2");
  second.domain_id = 11;
  StatusOr<std::unique_ptr<NodeLink>> pc2 = NodeLink::Create(second, "pc2");
  ASSERT_FALSE(pc2.ok());
  EXPECT_NE(pc2.status().message().find("one identity per domain"), std::string::npos)
      << pc2.status().message();
  DdsOptions open;
  open.rig = rig;
  open.domain_id = 11;
  EXPECT_FALSE(NodeLink::Create(open, "pc3").ok());
}

}  // namespace
}  // namespace kinmocap
