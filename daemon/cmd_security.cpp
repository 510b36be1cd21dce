// `frame security init | add-robot NAME`: the files of a secured swarm (DDS Security's
// builtin plugins: PKI-DH, Access-Permissions, AES-GCM-GMAC), made with Debian's `openssl`.
//
//   DIR/swarm.name                the swarm's name (the O= of every subject)
//   DIR/ca.key (0600), ca.pem     the swarm CA: identity CA and permissions CA at once
//   DIR/governance.xml, .p7s      the domain rules, S/MIME-signed by the CA
//   DIR/<robot>/key.pem (0600)    the robot's private key
//   DIR/<robot>/cert.pem          its certificate, subject O=<swarm>,CN=<robot>, signed by the CA
//   DIR/<robot>/permissions.xml, .p7s   publish only in partition <robot>, signed by the CA
//   DIR/<robot>/security.yaml     the config keys that point at these files
//
// Every file is made in a private temporary directory and moved into place only when all
// of a step succeeded, never over an existing file: a failed command leaves nothing half
// written, and an existing CA is never replaced (its robots would all be orphaned).
#include <fcntl.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "daemon/commands.hpp"

extern char** environ;

namespace frame::cli {

namespace {

namespace fs = std::filesystem;

// Certificates and permissions of a swarm are valid this long unless --days says otherwise.
constexpr int kDefaultValidityDays = 3650;
// The governance and every permissions document cover domain ids 0..230: Cyclone 0.10's
// access control parser refuses larger ones (the config accepts up to 232 unsecured).
constexpr int kMaxDomainId = 230;
constexpr const char* kCaKey = "ca.key";
constexpr const char* kCaCert = "ca.pem";
constexpr const char* kSwarmName = "swarm.name";
constexpr const char* kGovernanceXml = "governance.xml";
constexpr const char* kGovernance = "governance.p7s";

// Bad input (exit 2): a bad name, an existing CA, a missing CA.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Same rule as config robot_id: letters, digits, '_' and '-', 1..64 characters. Also what
// may appear unquoted in a subject name, a partition name and a file name.
void check_name(const std::string& what, const std::string& v) {
  bool ok = !v.empty() && v.size() <= 64;
  for (char c : v) ok = ok && (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-');
  if (!ok) throw UsageError(what + " \"" + v + "\": must be 1 to 64 letters, digits, '_' or '-'");
}

// Runs `openssl ARGS...` (no shell); throws with the command and openssl's stderr when it
// fails.
void openssl(const std::vector<std::string>& args, const fs::path& workdir) {
  std::vector<std::string> argv_s{"openssl"};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);

  const fs::path err_path = workdir / "openssl.stderr";
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_adddup2(&fa, STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "openssl", &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  std::string cmd;
  for (const auto& a : argv_s) cmd += (cmd.empty() ? "" : " ") + a;
  if (rc != 0)
    throw std::runtime_error("cannot run openssl (" + std::string(std::strerror(rc)) +
                             "): install Debian's openssl package");
  int st = 0;
  while (waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(st) && WEXITSTATUS(st) == 0) return;
  std::ifstream in(err_path);
  std::stringstream err;
  err << in.rdbuf();
  const std::string how = WIFEXITED(st) ? "exit status " + std::to_string(WEXITSTATUS(st))
                                        : "signal " + std::to_string(WTERMSIG(st));
  throw std::runtime_error("`" + cmd + "` failed (" + how + "):\n" + err.str());
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  if (!out) throw std::runtime_error("cannot write " + p.string());
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw UsageError("cannot read " + p.string());
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A private (0700) directory next to `dir` that is removed however the step ends.
class TempDir {
 public:
  explicit TempDir(const fs::path& dir) {
    std::string tmpl = (dir / ".frame-security.XXXXXX").string();
    if (!mkdtemp(tmpl.data())) throw std::runtime_error("cannot create a directory in " + dir.string() + ": " + std::strerror(errno));
    path_ = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// Moves a finished file into place unless the target exists (link() never replaces).
void install(const fs::path& from, const fs::path& to) {
  if (::link(from.c_str(), to.c_str()) != 0)
    throw std::runtime_error("cannot create " + to.string() + ": " + std::strerror(errno));
}

void make_private(const fs::path& p) {
  if (::chmod(p.c_str(), 0600) != 0) throw std::runtime_error("cannot chmod 0600 " + p.string());
}

// An openssl config of our own: the system's openssl.cnf may add extensions of its own.
std::string openssl_cnf() {
  return "[ req ]\n"
         "distinguished_name = dn\n"
         "prompt = no\n"
         "[ dn ]\n"
         "[ v3_ca ]\n"
         "basicConstraints = critical, CA:TRUE\n"
         "keyUsage = critical, keyCertSign, cRLSign, digitalSignature\n"
         "subjectKeyIdentifier = hash\n"
         "[ v3_robot ]\n"
         "basicConstraints = critical, CA:FALSE\n"
         "keyUsage = critical, digitalSignature, keyAgreement\n"
         "subjectKeyIdentifier = hash\n"
         "authorityKeyIdentifier = keyid\n";
}

// "YYYY-MM-DDTHH:MM:SS" in UTC, the validity format of permissions documents.
std::string utc_stamp(std::chrono::system_clock::time_point t) {
  const std::time_t tt = std::chrono::system_clock::to_time_t(t);
  std::tm tm{};
  gmtime_r(&tt, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", &tm);
  return buf;
}

std::string random_serial() {
  std::random_device rd;
  std::ostringstream s;
  s << "0x" << std::hex;
  // 64 random bits, the top nibble non-zero so that it is positive and of full length.
  s << (1 + rd() % 7);
  for (int i = 0; i < 15; ++i) s << rd() % 16;
  return s.str();
}

// The subject in the order RFC 2253 prints it (the last RDN of the certificate first):
// the form the permissions' <subject_name> is compared in.
std::string subject_rfc2253(const std::string& swarm, const std::string& robot) {
  return "CN=" + robot + ",O=" + swarm;
}
std::string subject_openssl(const std::string& swarm, const std::string& robot) {
  return "/O=" + swarm + "/CN=" + robot;
}

std::string governance_xml() {
  // Everything of the swarm is authenticated and encrypted: discovery, liveliness, the
  // RTPS messages and the data; no unauthenticated participant joins; every frame/*
  // topic needs read and write permission.
  return R"(<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>0</min><max>)" + std::to_string(kMaxDomainId) + R"(</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>frame/*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
)";
}

std::string permissions_xml(const std::string& swarm, const std::string& robot, int days) {
  const auto now = std::chrono::system_clock::now();
  // A minute back: a robot whose clock is slightly behind still accepts the document.
  const std::string not_before = utc_stamp(now - std::chrono::minutes(1));
  const std::string not_after = utc_stamp(now + std::chrono::hours(24) * days);
  // Publish: only the partition named after the robot, so that what it publishes can be
  // told apart from what other robots publish. Subscribe: every partition ("*"), so that
  // robots added to the swarm later need no new documents for the existing ones.
  return R"(<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name=")" + robot + R"(">
      <subject_name>)" + subject_rfc2253(swarm, robot) + R"(</subject_name>
      <validity>
        <not_before>)" + not_before + R"(</not_before>
        <not_after>)" + not_after + R"(</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range><min>0</min><max>)" + std::to_string(kMaxDomainId) + R"(</max></id_range>
        </domains>
        <publish>
          <topics><topic>frame/*</topic></topics>
          <partitions><partition>)" + robot + R"(</partition></partitions>
        </publish>
        <subscribe>
          <topics><topic>frame/*</topic></topics>
          <partitions><partition>*</partition></partitions>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
)";
}

// S/MIME signature by the CA, clear text inside (the format both vendors read).
void smime_sign(const fs::path& in, const fs::path& out, const fs::path& ca_cert,
                const fs::path& ca_key, const fs::path& work) {
  openssl({"smime", "-sign", "-text", "-in", in.string(), "-out", out.string(), "-signer",
           ca_cert.string(), "-inkey", ca_key.string()},
          work);
}

std::string yaml_quote(const fs::path& p) {
  std::string s = p.string(), o = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    o += c;
  }
  return o + "\"";
}

std::string config_keys(const fs::path& dir, const std::string& robot) {
  const fs::path rd = dir / robot;
  return "# DDS Security of robot " + robot + " (frame security add-robot). Also needed: robot_id: " +
         robot + "\n# and swarm.robots listing every robot of the swarm.\n"
         "security:\n"
         "  enabled: true\n"
         "  identity_ca: " + yaml_quote(dir / kCaCert) + "\n" +
         "  certificate: " + yaml_quote(rd / "cert.pem") + "\n" +
         "  private_key: " + yaml_quote(rd / "key.pem") + "\n" +
         "  permissions_ca: " + yaml_quote(dir / kCaCert) + "\n" +
         "  governance: " + yaml_quote(dir / kGovernance) + "\n" +
         "  permissions: " + yaml_quote(rd / "permissions.p7s") + "\n";
}

int run_init(const std::string& dir_arg, const std::string& swarm, int days) {
  check_name("swarm name", swarm);
  const fs::path dir = fs::absolute(dir_arg).lexically_normal();
  for (const char* f : {kCaKey, kCaCert, kSwarmName, kGovernance, kGovernanceXml})
    if (fs::exists(dir / f))
      throw UsageError((dir / f).string() + " exists: refusing to replace a swarm CA (its robots' "
                       "certificates would no longer be trusted); use another --dir");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw UsageError("cannot create " + dir.string() + ": " + ec.message());
  TempDir tmp(dir);
  const fs::path t = tmp.path();
  write_text(t / "openssl.cnf", openssl_cnf());
  const fs::path key = t / kCaKey, cert = t / kCaCert;
  openssl({"genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-out", key.string()}, t);
  make_private(key);
  openssl({"req", "-x509", "-new", "-config", (t / "openssl.cnf").string(), "-extensions", "v3_ca",
           "-key", key.string(), "-sha256", "-days", std::to_string(days), "-set_serial", random_serial(),
           "-subj", "/O=" + swarm + "/CN=" + swarm + " CA", "-out", cert.string()},
          t);
  write_text(t / kSwarmName, swarm + "\n");
  write_text(t / kGovernanceXml, governance_xml());
  smime_sign(t / kGovernanceXml, t / kGovernance, cert, key, t);
  // The key last: a swarm.name without a key is never left behind as "a CA".
  for (const char* f : {kCaCert, kSwarmName, kGovernanceXml, kGovernance, kCaKey}) install(t / f, dir / f);
  std::cout << "swarm \"" << swarm << "\" CA: " << (dir / kCaCert).string() << "\n"
            << "CA private key: " << (dir / kCaKey).string() << " (0600: keep it off the robots)\n"
            << "governance: " << (dir / kGovernance).string() << "\n"
            << "next: frame security add-robot NAME --dir " << dir.string() << "\n";
  return 0;
}

int run_add_robot(const std::string& dir_arg, const std::string& robot, int days) {
  check_name("robot id", robot);
  const fs::path dir = fs::absolute(dir_arg).lexically_normal();
  const fs::path ca_key = dir / kCaKey, ca_cert = dir / kCaCert;
  if (!fs::exists(ca_key) || !fs::exists(ca_cert) || !fs::exists(dir / kGovernance))
    throw UsageError(dir.string() + " holds no swarm CA (ca.key, ca.pem, governance.p7s): run "
                     "`frame security init --dir " + dir.string() + "` first");
  std::string swarm = read_text(dir / kSwarmName);
  while (!swarm.empty() && (swarm.back() == '\n' || swarm.back() == '\r')) swarm.pop_back();
  check_name("swarm name in " + (dir / kSwarmName).string(), swarm);
  const fs::path rd = dir / robot;
  if (fs::exists(rd)) throw UsageError(rd.string() + " exists: refusing to replace robot " + robot + "'s files");

  TempDir tmp(dir);
  const fs::path t = tmp.path();
  const fs::path out = t / robot;
  fs::create_directory(out);
  write_text(t / "openssl.cnf", openssl_cnf());
  const fs::path key = out / "key.pem", csr = t / "robot.csr", cert = out / "cert.pem";
  openssl({"genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-out", key.string()}, t);
  make_private(key);
  openssl({"req", "-new", "-config", (t / "openssl.cnf").string(), "-key", key.string(), "-subj",
           subject_openssl(swarm, robot), "-out", csr.string()},
          t);
  openssl({"x509", "-req", "-in", csr.string(), "-CA", ca_cert.string(), "-CAkey", ca_key.string(),
           "-set_serial", random_serial(), "-days", std::to_string(days), "-sha256", "-extfile",
           (t / "openssl.cnf").string(), "-extensions", "v3_robot", "-out", cert.string()},
          t);
  // The chain must verify, as the peers will check it.
  openssl({"verify", "-CAfile", ca_cert.string(), cert.string()}, t);
  write_text(out / "permissions.xml", permissions_xml(swarm, robot, days));
  smime_sign(out / "permissions.xml", out / "permissions.p7s", ca_cert, ca_key, t);
  write_text(out / "security.yaml", config_keys(dir, robot));
  // One rename of the finished directory: the robot's files appear all at once or not at all.
  if (::rename(out.c_str(), rd.c_str()) != 0)
    throw std::runtime_error("cannot create " + rd.string() + ": " + std::strerror(errno));
  std::cout << config_keys(dir, robot);
  return 0;
}

template <class F>
void guarded(Status& status, F f) {
  try {
    status.exit_code = f();
  } catch (const UsageError& e) {
    spdlog::error("{}", e.what());
    status.exit_code = 2;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    status.exit_code = 1;
  }
}

}  // namespace

void add_security_commands(CLI::App& app, Status& status) {
  auto* sec = app.add_subcommand("security", "Files of a secured swarm (DDS Security): CA, robot certificates, "
                                             "signed governance and permissions, made with openssl");
  sec->require_subcommand(1);

  struct Options {
    std::string dir, swarm = "frame", robot;
    int days = kDefaultValidityDays;
  };
  auto o = std::make_shared<Options>();

  auto* init = sec->add_subcommand("init", "Create the swarm CA (EC P-256) and the signed governance in --dir; "
                                           "refuses to replace an existing CA");
  init->add_option("--dir", o->dir, "Directory of the swarm's security files")->required();
  init->add_option("--swarm", o->swarm, "Swarm name: the O= of every certificate subject")->capture_default_str();
  init->add_option("--days", o->days, "Validity of the CA certificate (days)")->capture_default_str()->check(CLI::Range(1, 36500));
  init->callback([o, &status] { guarded(status, [&] { return run_init(o->dir, o->swarm, o->days); }); });

  auto* add = sec->add_subcommand("add-robot", "Create a robot's key, certificate (signed by the CA) and signed "
                                               "permissions in DIR/NAME; prints its config keys");
  add->add_option("name", o->robot, "Robot id (config robot_id)")->required();
  add->add_option("--dir", o->dir, "Directory of `frame security init`")->required();
  add->add_option("--days", o->days, "Validity of the certificate and permissions (days)")->capture_default_str()->check(CLI::Range(1, 36500));
  add->callback([o, &status] { guarded(status, [&] { return run_add_robot(o->dir, o->robot, o->days); }); });
}

}  // namespace frame::cli
