#include "kinmocap/net/rig_keys.h"

#include "kinmocap/io/file_util.h"
#include "kinmocap/io/svg_plot.h"  // XmlEscape
#include "kinmocap/net/dds_participant.h"
#include "kinmocap/util/check.h"

#include <ctime>
#include <memory>
#include <nlohmann/json.hpp>
#include <openssl/bio.h>
#include <openssl/bn.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/rand.h>
#include <openssl/x509.h>
#include <openssl/x509v3.h>
#include <set>
#include <stdexcept>

namespace kinmocap {
namespace {

constexpr std::int64_t kBackdateS = 3600;  // certificates valid from an hour before they are made

struct BioFree {
  void operator()(BIO* p) const { BIO_free_all(p); }
};
struct KeyFree {
  void operator()(EVP_PKEY* p) const { EVP_PKEY_free(p); }
};
struct X509Free {
  void operator()(X509* p) const { X509_free(p); }
};
struct Pkcs7Free {
  void operator()(PKCS7* p) const { PKCS7_free(p); }
};
struct StoreFree {
  void operator()(X509_STORE* p) const { X509_STORE_free(p); }
};
struct StoreCtxFree {
  void operator()(X509_STORE_CTX* p) const { X509_STORE_CTX_free(p); }
};
using Bio = std::unique_ptr<BIO, BioFree>;
using Key = std::unique_ptr<EVP_PKEY, KeyFree>;
using Cert = std::unique_ptr<X509, X509Free>;

// OpenSSL's error queue as one line (and emptied).
std::string OpenSslError(const std::string& what) {
  std::string text = what;
  unsigned long code = 0;
  bool first = true;
  while ((code = ERR_get_error()) != 0) {
    char buffer[256];
    ERR_error_string_n(code, buffer, sizeof(buffer));
    text += first ? ": " : "; ";
    text += buffer;
    first = false;
  }
  return text;
}

std::string BioText(BIO* bio) {
  char* data = nullptr;
  const long size = BIO_get_mem_data(bio, &data);
  return size > 0 ? std::string(data, static_cast<std::size_t>(size)) : std::string();
}

StatusOr<Key> NewKey() {
  Key key(EVP_EC_gen("P-256"));
  if (!key) return InternalError(OpenSslError("cannot make an ECDSA P-256 key"));
  return key;
}

std::string SubjectOrganization(std::string_view rig) { return "kinmocap rig " + std::string(rig); }

Status AddExtension(X509* cert, X509* issuer, int nid, const char* value) {
  X509V3_CTX context;
  X509V3_set_ctx_nodb(&context);
  X509V3_set_ctx(&context, issuer, cert, nullptr, nullptr, 0);
  X509_EXTENSION* extension = X509V3_EXT_conf_nid(nullptr, &context, nid, value);
  if (extension == nullptr) return InternalError(OpenSslError(std::string("certificate extension ") + value));
  const int ok = X509_add_ext(cert, extension, -1);
  X509_EXTENSION_free(extension);
  if (ok != 1) return InternalError(OpenSslError(std::string("certificate extension ") + value));
  return Status::Ok();
}

// A certificate of `key` for CN=common_name, O=kinmocap rig <rig>; self-signed when `issuer` is null. A CA
// that `is_signer` also signs documents (S/MIME: digitalSignature).
StatusOr<Cert> MakeCertificate(std::string_view rig,
                               const std::string& common_name,
                               EVP_PKEY* key,
                               X509* issuer,
                               EVP_PKEY* issuer_key,
                               bool is_ca,
                               bool is_signer,
                               std::int64_t not_before_unix_s,
                               std::int64_t not_after_unix_s) {
  Cert cert(X509_new());
  if (!cert) return InternalError(OpenSslError("cannot make a certificate"));
  bool ok = X509_set_version(cert.get(), 2) == 1;  // X.509 v3
  unsigned char serial_bytes[16];
  ok = ok && RAND_bytes(serial_bytes, sizeof(serial_bytes)) == 1;
  serial_bytes[0] &= 0x7f;  // positive
  BIGNUM* serial = BN_bin2bn(serial_bytes, sizeof(serial_bytes), nullptr);
  ok = ok && serial != nullptr && BN_to_ASN1_INTEGER(serial, X509_get_serialNumber(cert.get())) != nullptr;
  BN_free(serial);
  ok =
      ok && ASN1_TIME_set(X509_getm_notBefore(cert.get()), static_cast<time_t>(not_before_unix_s)) != nullptr;
  ok = ok && ASN1_TIME_set(X509_getm_notAfter(cert.get()), static_cast<time_t>(not_after_unix_s)) != nullptr;
  X509_NAME* name = X509_get_subject_name(cert.get());
  const std::string organization = SubjectOrganization(rig);
  ok = ok && X509_NAME_add_entry_by_txt(name,
                                        "O",
                                        MBSTRING_UTF8,
                                        reinterpret_cast<const unsigned char*>(organization.c_str()),
                                        -1,
                                        -1,
                                        0) == 1;
  ok = ok && X509_NAME_add_entry_by_txt(name,
                                        "CN",
                                        MBSTRING_UTF8,
                                        reinterpret_cast<const unsigned char*>(common_name.c_str()),
                                        -1,
                                        -1,
                                        0) == 1;
  X509* signer = issuer != nullptr ? issuer : cert.get();
  ok = ok && X509_set_issuer_name(cert.get(), X509_get_subject_name(signer)) == 1;
  ok = ok && X509_set_pubkey(cert.get(), key) == 1;
  if (!ok) return InternalError(OpenSslError("cannot fill the certificate of '" + common_name + "'"));
  KINMOCAP_RETURN_IF_ERROR(AddExtension(cert.get(), signer, NID_subject_key_identifier, "hash"));
  if (is_ca) {
    KINMOCAP_RETURN_IF_ERROR(AddExtension(cert.get(), signer, NID_basic_constraints, "critical,CA:TRUE"));
    KINMOCAP_RETURN_IF_ERROR(AddExtension(
        cert.get(),
        signer,
        NID_key_usage,
        is_signer ? "critical,keyCertSign,cRLSign,digitalSignature" : "critical,keyCertSign,cRLSign"));
  } else {
    KINMOCAP_RETURN_IF_ERROR(AddExtension(cert.get(), signer, NID_authority_key_identifier, "keyid:always"));
    KINMOCAP_RETURN_IF_ERROR(AddExtension(cert.get(), signer, NID_basic_constraints, "critical,CA:FALSE"));
    KINMOCAP_RETURN_IF_ERROR(
        AddExtension(cert.get(), signer, NID_key_usage, "critical,digitalSignature,keyAgreement"));
  }
  if (X509_sign(cert.get(), issuer_key != nullptr ? issuer_key : key, EVP_sha256()) <= 0) {
    return InternalError(OpenSslError("cannot sign the certificate of '" + common_name + "'"));
  }
  return cert;
}

StatusOr<std::string> CertificatePem(X509* cert) {
  Bio out(BIO_new(BIO_s_mem()));
  if (!out || PEM_write_bio_X509(out.get(), cert) != 1) return InternalError(OpenSslError("PEM"));
  return BioText(out.get());
}

StatusOr<std::string> PrivateKeyPem(EVP_PKEY* key) {
  Bio out(BIO_new(BIO_s_mem()));
  if (!out || PEM_write_bio_PrivateKey(out.get(), key, nullptr, nullptr, 0, nullptr, nullptr) != 1) {
    return InternalError(OpenSslError("PEM"));
  }
  return BioText(out.get());
}

// S/MIME, as `openssl smime -sign -text` writes it (detached signature, text/plain content): what Cyclone's
// access control plugin reads.
StatusOr<std::string> SignDocument(const std::string& document, X509* signer, EVP_PKEY* key) {
  const int flags = PKCS7_DETACHED | PKCS7_TEXT;
  Bio in(BIO_new_mem_buf(document.data(), static_cast<int>(document.size())));
  std::unique_ptr<PKCS7, Pkcs7Free> signature(in ? PKCS7_sign(signer, key, nullptr, in.get(), flags)
                                                 : nullptr);
  if (!signature) return InternalError(OpenSslError("cannot sign a document"));
  Bio again(BIO_new_mem_buf(document.data(), static_cast<int>(document.size())));
  Bio out(BIO_new(BIO_s_mem()));
  if (!again || !out || SMIME_write_PKCS7(out.get(), signature.get(), again.get(), flags) != 1) {
    return InternalError(OpenSslError("cannot write a signed document"));
  }
  return BioText(out.get());
}

std::string Rfc2253Subject(X509* cert) {
  Bio out(BIO_new(BIO_s_mem()));
  X509_NAME_print_ex(out.get(), X509_get_subject_name(cert), 0, XN_FLAG_RFC2253);
  return BioText(out.get());
}

std::string UtcTime(std::int64_t unix_s, const char* format) {
  const std::time_t t = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buffer[32];
  std::strftime(buffer, sizeof(buffer), format, &tm);
  return buffer;
}

constexpr char kDomainsXml[] = "<domains><id_range><min>0</min><max>230</max></id_range></domains>";

std::string TopicListXml(std::string_view rig, const std::vector<std::string>& topics) {
  std::string xml = "<topics>";
  for (const std::string& topic : topics) {
    xml += "<topic>rt/kinmocap/" + std::string(rig) + "/" + topic + "</topic>";
  }
  // Cyclone refuses a writer or reader that no partition rule allows (even in the default partition).
  xml += "</topics><partitions><partition>*</partition></partitions>";
  return xml;
}

StatusOr<std::string> ReadPem(const std::filesystem::path& path, const std::string& what) {
  StatusOr<std::string> text = ReadFileToString(path);
  if (!text.ok()) {
    return FailedPreconditionError(
        path.string() + ": " + what +
        " is missing or unreadable (make the rig's keys with kinmocap rig-keys, and "
        "copy its public files and this participant's folder to this PC)");
  }
  return text;
}

StatusOr<Cert> ParseCertificate(const std::string& pem, const std::filesystem::path& path) {
  Bio in(BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size())));
  Cert cert(in ? PEM_read_bio_X509(in.get(), nullptr, nullptr, nullptr) : nullptr);
  ERR_clear_error();
  if (!cert) return FailedPreconditionError(path.string() + ": not a PEM certificate");
  return cert;
}

std::string NameEntry(X509* cert, int nid) {
  X509_NAME* name = X509_get_subject_name(cert);
  const int index = X509_NAME_get_index_by_NID(name, nid, -1);
  if (index < 0) return {};
  ASN1_STRING* data = X509_NAME_ENTRY_get_data(X509_NAME_get_entry(name, index));
  unsigned char* utf8 = nullptr;
  const int size = ASN1_STRING_to_UTF8(&utf8, data);
  if (size < 0) return {};
  std::string text(reinterpret_cast<char*>(utf8), static_cast<std::size_t>(size));
  OPENSSL_free(utf8);
  return text;
}

std::int64_t UnixTimeOf(const ASN1_TIME* time) {
  std::tm tm{};
  if (ASN1_TIME_to_tm(time, &tm) != 1) return 0;
  return static_cast<std::int64_t>(timegm(&tm));
}

}  // namespace

std::string_view RigRoleName(RigRole role) {
  switch (role) {
    case RigRole::kNode:
      return "node";
    case RigRole::kServer:
      return "server";
    case RigRole::kReader:
      return "reader";
  }
  return "?";
}

bool ValidIdentityName(std::string_view name) {
  if (name.empty() || name.size() > 64 || name[0] == '.') return false;
  // The keys folder's own entries.
  for (const char* reserved :
       {"ca", "identity_ca.pem", "permissions_ca.pem", "governance.p7s", "rig-keys.json"}) {
    if (name == reserved) return false;
  }
  for (char c : name) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
                    c == '.' || c == '-';
    if (!ok) return false;
  }
  return true;
}

void RigKeysOptions::Check() const {
  DdsOptions dds;
  dds.rig = rig;
  dds.Check();  // the rig's name rules
  THROW_CHECK(!nodes.empty(), "nodes: a rig has at least one capture node");
  std::set<std::string> names;
  const auto add = [&](const std::string& name, const char* field) {
    THROW_CHECK(ValidIdentityName(name),
                std::string(field) + ": '" + name +
                    "' is not an identity name (1-64 characters of A-Z a-z 0-9 _ . -, not starting with "
                    "'.', not a name of the keys folder's own: ca, identity_ca.pem, permissions_ca.pem, "
                    "governance.p7s, "
                    "rig-keys.json)");
    THROW_CHECK(names.insert(name).second, std::string(field) + ": '" + name + "' is named twice");
  };
  for (const std::string& node : nodes) add(node, "nodes");
  add(server, "server");
  for (const std::string& reader : readers) add(reader, "readers");
  THROW_CHECK(ca_days >= 1 && ca_days <= 36500, "ca_days must be in [1, 36500]");
  THROW_CHECK(identity_days >= 1 && identity_days <= ca_days, "identity_days must be in [1, ca_days]");
}

std::vector<std::string> RigRoleTopics(RigRole role, bool publish) {
  switch (role) {
    case RigRole::kNode:
      return publish ? std::vector<std::string>{"nodes", "body_frames", "imu", "health"}
                     : std::vector<std::string>{"control", "clock"};
    case RigRole::kServer:
      return publish ? std::vector<std::string>{"control", "clock", "fused"}
                     : std::vector<std::string>{"nodes", "body_frames", "imu", "health"};
    case RigRole::kReader:
      return publish ? std::vector<std::string>{} : std::vector<std::string>{"fused"};
  }
  return {};
}

std::string RigGovernanceXml() {
  std::string xml =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" "
      "xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/"
      "omg_shared_ca_governance.xsd\">\n"
      "  <domain_access_rules>\n"
      "    <domain_rule>\n"
      "      ";
  xml += kDomainsXml;
  xml +=
      "\n"
      "      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>\n"
      "      <enable_join_access_control>true</enable_join_access_control>\n"
      "      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>\n"
      "      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>\n"
      "      <rtps_protection_kind>NONE</rtps_protection_kind>\n"
      "      <topic_access_rules>\n"
      "        <topic_rule>\n"
      "          <topic_expression>*</topic_expression>\n"
      "          <enable_discovery_protection>true</enable_discovery_protection>\n"
      "          <enable_liveliness_protection>true</enable_liveliness_protection>\n"
      "          <enable_read_access_control>true</enable_read_access_control>\n"
      "          <enable_write_access_control>true</enable_write_access_control>\n"
      "          <metadata_protection_kind>SIGN</metadata_protection_kind>\n"
      "          <data_protection_kind>ENCRYPT</data_protection_kind>\n"
      "        </topic_rule>\n"
      "      </topic_access_rules>\n"
      "    </domain_rule>\n"
      "  </domain_access_rules>\n"
      "</dds>\n";
  return xml;
}

std::string RigPermissionsXml(std::string_view rig,
                              std::string_view identity,
                              RigRole role,
                              std::string_view subject,
                              std::int64_t not_before_unix_s,
                              std::int64_t not_after_unix_s) {
  constexpr char kXmlTime[] = "%Y-%m-%dT%H:%M:%S";
  std::string xml =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" "
      "xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/"
      "omg_shared_ca_permissions.xsd\">\n"
      "  <permissions>\n";
  xml += "    <grant name=\"" + std::string(identity) + "\">\n";
  xml += "      <subject_name>" + XmlEscape(subject) + "</subject_name>\n";
  xml += "      <validity><not_before>" + UtcTime(not_before_unix_s, kXmlTime) + "</not_before><not_after>" +
         UtcTime(not_after_unix_s, kXmlTime) + "</not_after></validity>\n";
  xml += "      <allow_rule>\n        ";
  xml += kDomainsXml;
  xml += "\n";
  const std::vector<std::string> published = RigRoleTopics(role, true);
  const std::vector<std::string> subscribed = RigRoleTopics(role, false);
  if (!published.empty()) xml += "        <publish>" + TopicListXml(rig, published) + "</publish>\n";
  if (!subscribed.empty()) xml += "        <subscribe>" + TopicListXml(rig, subscribed) + "</subscribe>\n";
  xml +=
      "      </allow_rule>\n"
      "      <default>DENY</default>\n"
      "    </grant>\n"
      "  </permissions>\n"
      "</dds>\n";
  return xml;
}

StatusOr<std::vector<RigKeyFile>> MakeRigKeys(const RigKeysOptions& options, std::int64_t now_unix_s) {
  try {
    options.Check();
  } catch (const std::invalid_argument& e) {
    return InvalidArgumentError(e.what());
  }
  const std::int64_t not_before = now_unix_s - kBackdateS;
  const std::int64_t ca_not_after = now_unix_s + std::int64_t{86400} * options.ca_days;
  const std::int64_t identity_not_after = now_unix_s + std::int64_t{86400} * options.identity_days;
  std::vector<RigKeyFile> files;

  KINMOCAP_ASSIGN_OR_RETURN(Key identity_ca_key, NewKey());
  KINMOCAP_ASSIGN_OR_RETURN(Cert identity_ca,
                            MakeCertificate(options.rig,
                                            "identity CA",
                                            identity_ca_key.get(),
                                            nullptr,
                                            nullptr,
                                            true,
                                            false,
                                            not_before,
                                            ca_not_after));
  KINMOCAP_ASSIGN_OR_RETURN(Key permissions_ca_key, NewKey());
  KINMOCAP_ASSIGN_OR_RETURN(Cert permissions_ca,
                            MakeCertificate(options.rig,
                                            "permissions CA",
                                            permissions_ca_key.get(),
                                            nullptr,
                                            nullptr,
                                            true,
                                            true,
                                            not_before,
                                            ca_not_after));
  KINMOCAP_ASSIGN_OR_RETURN(std::string pem, CertificatePem(identity_ca.get()));
  files.push_back({"identity_ca.pem", std::move(pem), false});
  KINMOCAP_ASSIGN_OR_RETURN(pem, CertificatePem(permissions_ca.get()));
  files.push_back({"permissions_ca.pem", std::move(pem), false});
  KINMOCAP_ASSIGN_OR_RETURN(pem, PrivateKeyPem(identity_ca_key.get()));
  files.push_back({"ca/identity_ca.key", std::move(pem), true});
  KINMOCAP_ASSIGN_OR_RETURN(pem, PrivateKeyPem(permissions_ca_key.get()));
  files.push_back({"ca/permissions_ca.key", std::move(pem), true});
  KINMOCAP_ASSIGN_OR_RETURN(std::string governance,
                            SignDocument(RigGovernanceXml(), permissions_ca.get(), permissions_ca_key.get()));
  files.push_back({"governance.p7s", std::move(governance), false});

  nlohmann::json summary;
  summary["rig"] = options.rig;
  summary["made_utc"] = UtcTime(now_unix_s, "%Y-%m-%dT%H:%M:%SZ");
  summary["ca_valid_until_utc"] = UtcTime(ca_not_after, "%Y-%m-%dT%H:%M:%SZ");
  summary["identities"] = nlohmann::json::array();
  std::vector<std::pair<std::string, RigRole>> identities;
  for (const std::string& node : options.nodes) identities.emplace_back(node, RigRole::kNode);
  identities.emplace_back(options.server, RigRole::kServer);
  for (const std::string& reader : options.readers) identities.emplace_back(reader, RigRole::kReader);
  for (const auto& [name, role] : identities) {
    KINMOCAP_ASSIGN_OR_RETURN(Key key, NewKey());
    KINMOCAP_ASSIGN_OR_RETURN(Cert cert,
                              MakeCertificate(options.rig,
                                              name,
                                              key.get(),
                                              identity_ca.get(),
                                              identity_ca_key.get(),
                                              false,
                                              false,
                                              not_before,
                                              identity_not_after));
    const std::string subject = Rfc2253Subject(cert.get());
    KINMOCAP_ASSIGN_OR_RETURN(
        std::string permissions,
        SignDocument(RigPermissionsXml(options.rig, name, role, subject, not_before, identity_not_after),
                     permissions_ca.get(),
                     permissions_ca_key.get()));
    KINMOCAP_ASSIGN_OR_RETURN(pem, CertificatePem(cert.get()));
    files.push_back({name + "/identity.pem", std::move(pem), false});
    KINMOCAP_ASSIGN_OR_RETURN(pem, PrivateKeyPem(key.get()));
    files.push_back({name + "/identity.key", std::move(pem), true});
    files.push_back({name + "/permissions.p7s", std::move(permissions), false});
    summary["identities"].push_back({{"name", name},
                                     {"role", std::string(RigRoleName(role))},
                                     {"subject", subject},
                                     {"valid_until_utc", UtcTime(identity_not_after, "%Y-%m-%dT%H:%M:%SZ")}});
  }
  files.push_back({"rig-keys.json", summary.dump(2) + "\n", false});
  return files;
}

RigSecurityFiles RigSecurityFilesOf(const std::filesystem::path& keys, std::string_view identity) {
  RigSecurityFiles files;
  files.identity_ca = keys / "identity_ca.pem";
  files.permissions_ca = keys / "permissions_ca.pem";
  files.governance = keys / "governance.p7s";
  const std::filesystem::path own = keys / std::string(identity);
  files.identity_certificate = own / "identity.pem";
  files.private_key = own / "identity.key";
  files.permissions = own / "permissions.p7s";
  return files;
}

Status CheckRigSecurityFiles(const RigSecurityFiles& files,
                             std::string_view rig,
                             std::string_view identity,
                             std::int64_t now_unix_s) {
  if (!ValidIdentityName(identity)) {
    return InvalidArgumentError("identity '" + std::string(identity) + "' is not an identity name");
  }
  KINMOCAP_ASSIGN_OR_RETURN(const std::string ca_pem, ReadPem(files.identity_ca, "the rig's identity CA"));
  KINMOCAP_RETURN_IF_ERROR(ReadPem(files.permissions_ca, "the rig's permissions CA").status());
  KINMOCAP_RETURN_IF_ERROR(ReadPem(files.governance, "the rig's governance document").status());
  KINMOCAP_ASSIGN_OR_RETURN(
      const std::string cert_pem,
      ReadPem(files.identity_certificate, "the certificate of '" + std::string(identity) + "'"));
  KINMOCAP_RETURN_IF_ERROR(
      ReadPem(files.private_key, "the private key of '" + std::string(identity) + "'").status());
  KINMOCAP_RETURN_IF_ERROR(
      ReadPem(files.permissions, "the permissions of '" + std::string(identity) + "'").status());
  KINMOCAP_ASSIGN_OR_RETURN(Cert ca, ParseCertificate(ca_pem, files.identity_ca));
  KINMOCAP_ASSIGN_OR_RETURN(Cert cert, ParseCertificate(cert_pem, files.identity_certificate));
  const std::string path = files.identity_certificate.string();
  const std::string organization = NameEntry(cert.get(), NID_organizationName);
  if (organization != SubjectOrganization(rig)) {
    return FailedPreconditionError(path + ": the certificate is of '" + organization + "', not of rig '" +
                                   std::string(rig) + "' (--rig, --keys)");
  }
  const std::string common_name = NameEntry(cert.get(), NID_commonName);
  if (common_name != identity) {
    return FailedPreconditionError(path + ": the certificate is of '" + common_name + "', not of '" +
                                   std::string(identity) + "' (--identity / --name)");
  }
  const std::int64_t not_before = UnixTimeOf(X509_get0_notBefore(cert.get()));
  const std::int64_t not_after = UnixTimeOf(X509_get0_notAfter(cert.get()));
  if (now_unix_s >= not_after) {
    return FailedPreconditionError(path + ": the certificate of '" + std::string(identity) + "' expired on " +
                                   UtcTime(not_after, "%Y-%m-%d") + " (make new keys: kinmocap rig-keys)");
  }
  if (now_unix_s < not_before) {
    return FailedPreconditionError(path + ": the certificate of '" + std::string(identity) +
                                   "' is valid only from " + UtcTime(not_before, "%Y-%m-%d %H:%M UTC") +
                                   " (is this PC's clock right?)");
  }
  std::unique_ptr<X509_STORE, StoreFree> store(X509_STORE_new());
  std::unique_ptr<X509_STORE_CTX, StoreCtxFree> context(X509_STORE_CTX_new());
  if (!store || !context || X509_STORE_add_cert(store.get(), ca.get()) != 1 ||
      X509_STORE_CTX_init(context.get(), store.get(), cert.get(), nullptr) != 1) {
    return InternalError(OpenSslError("cannot check a certificate"));
  }
  X509_STORE_CTX_set_time(context.get(), 0, static_cast<time_t>(now_unix_s));
  if (X509_verify_cert(context.get()) != 1) {
    const int error = X509_STORE_CTX_get_error(context.get());
    ERR_clear_error();
    return FailedPreconditionError(path + ": the certificate of '" + std::string(identity) +
                                   "' is not signed by this rig's identity CA (" +
                                   files.identity_ca.string() + "): " + X509_verify_cert_error_string(error));
  }
  return Status::Ok();
}

}  // namespace kinmocap
