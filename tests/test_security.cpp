// DDS Security on both vendors (README "Securing a swarm"): `frame security init/add-robot`
// make a swarm CA, robot certificates and signed documents; secured transports exchange
// messages (Fast DDS, Cyclone, mixed); a participant without credentials or with another
// CA's reads nothing and injects nothing; a certified robot cannot speak for another.
// The other participants run in their own processes (tests/security_peer.cpp), as robots
// do. Everything on loopback (the default interfaces).
#include <gtest/gtest.h>

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include "config/config.hpp"
#include "security_daemon.hpp"
#include "test_transport_common.hpp"

extern char** environ;

using namespace frame::test;
namespace fs = std::filesystem;

namespace {

const std::string kFrame = FRAME_BINARY_DIR "/daemon/frame";
const std::vector<std::string> kSwarm{"robot1", "robot2", "robot3"};

// Runs a shell command (only our own binaries and openssl on temp files); output with stderr.
int sh(const std::string& cmd, std::string* out = nullptr) {
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return -1;
  std::string o;
  std::array<char, 4096> buf{};
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) o.append(buf.data(), n);
  const int st = pclose(p);
  if (out) *out = o;
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Files {
  std::string ca, cert, key, pca, gov, perm;
};

// Two swarms of the same name made by `frame security`: the real one (robot1..3) and
// another CA's (robot3), plus robot2's real certificate with permissions of its own making
// (signed by the other CA, allowing it to publish everywhere).
struct Swarms {
  fs::path root, real, other;
  std::string error;  // non-empty when the setup failed (every test then fails with it)

  Swarms() {
    root = fs::temp_directory_path() / ("frame-test-security-" + std::to_string(getpid()));
    fs::remove_all(root);
    real = root / "real";
    other = root / "other";
    std::string out;
    const std::vector<std::string> cmds{
        kFrame + " security init --dir " + real.string() + " --swarm testswarm",
        kFrame + " security add-robot robot1 --dir " + real.string(),
        kFrame + " security add-robot robot2 --dir " + real.string(),
        kFrame + " security add-robot robot3 --dir " + real.string(),
        kFrame + " security init --dir " + other.string() + " --swarm testswarm",
        kFrame + " security add-robot robot3 --dir " + other.string(),
        kFrame + " security add-robot robot2 --dir " + other.string()};
    for (const auto& c : cmds) {
      if (sh(c, &out) != 0) {
        error = c + ": " + out;
        return;
      }
    }
    // robot2's forged permissions: the other CA's document for robot2, edited to publish in
    // every partition and re-signed by the other CA.
    const fs::path xml = other / "robot2" / "permissions.xml";
    std::string doc = slurp(xml);
    const std::string from = "<partition>robot2</partition></partitions>\n        </publish>";
    const auto at = doc.find(from);
    if (at == std::string::npos) {
      error = "permissions.xml has no publish partition robot2";
      return;
    }
    doc.replace(at, std::string("<partition>robot2</partition>").size(), "<partition>*</partition>");
    std::ofstream(root / "forged.xml") << doc;
    const std::string sign = "openssl smime -sign -text -in " + (root / "forged.xml").string() +
                             " -out " + (root / "forged.p7s").string() + " -signer " +
                             (other / "ca.pem").string() + " -inkey " + (other / "ca.key").string();
    if (sh(sign, &out) != 0) error = sign + ": " + out;
  }
  ~Swarms() { fs::remove_all(root); }

  Files robot(const fs::path& swarm, const std::string& r) const {
    return {(swarm / "ca.pem").string(),          (swarm / r / "cert.pem").string(),
            (swarm / r / "key.pem").string(),     (swarm / "ca.pem").string(),
            (swarm / "governance.p7s").string(), (swarm / r / "permissions.p7s").string()};
  }
  // robot2's real identity, the other CA as its permissions CA and its forged permissions.
  Files forged_robot2() const {
    Files f = robot(real, "robot2");
    f.pca = (other / "ca.pem").string();
    f.gov = (other / "governance.p7s").string();
    f.perm = (root / "forged.p7s").string();
    return f;
  }
};

const Swarms& swarms() {
  static Swarms s;
  return s;
}

TransportConfig secured(const std::string& backend, int domain, const std::string& robot, const Files& f) {
  TransportConfig c;
  c.backend = backend;
  c.domain_id = domain;
  c.robot_id = robot;
  c.participant_name = "test_security-" + robot;
  c.swarm_robots = kSwarm;
  c.security.enabled = true;
  c.security.identity_ca = f.ca;
  c.security.certificate = f.cert;
  c.security.private_key = f.key;
  c.security.permissions_ca = f.pca;
  c.security.governance = f.gov;
  c.security.permissions = f.perm;
  return c;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ",") + x;
  return s;
}

// A participant in another process (tests/security_peer.cpp); output() waits for its end.
class Peer {
 public:
  Peer(const std::string& backend, int domain, const std::string& robot, const Files* f,
       const std::vector<std::string>& claims, double seconds, bool raw = false,
       const std::string& extra = "") {
    std::vector<std::string> args{FRAME_SECURITY_PEER, "backend=" + backend, "domain=" + std::to_string(domain),
                                  "robot=" + robot, "seconds=" + std::to_string(seconds),
                                  "claims=" + join(claims), "swarm=" + join(kSwarm)};
    if (raw) args.push_back("raw=1");
    if (!extra.empty()) args.push_back(extra);
    if (f) {
      for (const auto& [k, v] : std::vector<std::pair<std::string, std::string>>{
               {"ca", f->ca}, {"cert", f->cert}, {"key", f->key}, {"pca", f->pca}, {"gov", f->gov}, {"perm", f->perm}})
        args.push_back(k + "=" + v);
    }
    int out[2];
    if (pipe(out) != 0) throw std::runtime_error("pipe");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, out[1], 1);
    posix_spawn_file_actions_addclose(&fa, out[0]);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, FRAME_SECURITY_PEER, &fa, nullptr, argv.data(), environ) != 0)
      throw std::runtime_error("cannot start " FRAME_SECURITY_PEER);
    posix_spawn_file_actions_destroy(&fa);
    close(out[1]);
    fd_ = out[0];
    deadline_ = std::chrono::steady_clock::now() +
                std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(seconds + kExitGraceS));
  }
  ~Peer() { output(); }

  // Everything the peer printed, once it has ended. A peer that has not ended kExitGraceS
  // after its run (a vendor stuck in its own shutdown) is killed, and that is in the output:
  // the test then fails on what it reads, in seconds, not at ctest's timeout.
  const std::string& output() {
    if (fd_ < 0) return out_;
    std::array<char, 4096> buf{};
    for (;;) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline_ - std::chrono::steady_clock::now());
      pollfd p{fd_, POLLIN, 0};
      const int ready = left.count() <= 0 ? 0 : poll(&p, 1, static_cast<int>(left.count()));
      if (ready < 0 && errno == EINTR) continue;
      if (ready <= 0) {  // the deadline passed, or poll itself failed: either way the peer is not read to its end
        kill(pid_, SIGKILL);
        killed_ = true;
        out_ += "\n[killed: security_peer had not ended " + std::to_string(kExitGraceS) + " s after its run" +
                (ready < 0 ? std::string(" (poll: ") + std::strerror(errno) + ")" : std::string()) + "]\n";
        break;
      }
      const ssize_t n = read(fd_, buf.data(), buf.size());
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      out_.append(buf.data(), static_cast<size_t>(n));
    }
    close(fd_);
    fd_ = -1;
    int st = 0;
    while (waitpid(pid_, &st, 0) < 0 && errno == EINTR) {
    }
    return out_;
  }
  bool got(const std::string& line) { return output().find("got " + line + "\n") != std::string::npos; }
  bool got_anything() { return output().find("got ") != std::string::npos; }
  // Whether the peer ended by itself, rather than being killed by output().
  bool ended() {
    output();
    return !killed_;
  }

 private:
  static constexpr double kExitGraceS = 60.0;  // a peer's shutdown takes < 1 s unloaded
  pid_t pid_ = -1;
  int fd_ = -1;
  bool killed_ = false;
  std::string out_;
  std::chrono::steady_clock::time_point deadline_;
};

bool has(Collector& c, const std::string& robot) {
  std::lock_guard<std::mutex> l(c.m);
  for (const auto& d : c.descriptors)
    if (d.robot_id == robot) return true;
  for (const auto& m : c.merges)
    if (m.robot_id == robot) return true;
  return false;
}

// Publishes robot's batch and result every 300 ms until done() or `seconds` pass.
template <class Pred>
bool publish_until(Transport& t, const std::string& robot, double seconds, Pred done) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  uint32_t batch = 0;
  while (std::chrono::steady_clock::now() < end) {
    t.publish(sample_batch(robot, batch++, 3));
    t.publish(sample_merge(robot, "robot9"));
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
  }
  return done();
}

// ---- frame security ---------------------------------------------------------------------

TEST(SecurityCli, InitAndAddRobotMakeAVerifiableSwarm) {
  const Swarms& s = swarms();
  ASSERT_EQ(s.error, "");
  const fs::path r1 = s.real / "robot1";
  for (const fs::path& p : std::vector<fs::path>{s.real / "ca.key", r1 / "key.pem"}) {
    struct stat st {};
    ASSERT_EQ(stat(p.c_str(), &st), 0) << p;
    EXPECT_EQ(st.st_mode & 0777, 0600u) << p << " is a private key";
  }
  std::string out;
  EXPECT_EQ(sh("openssl verify -CAfile " + (s.real / "ca.pem").string() + " " + (r1 / "cert.pem").string(), &out), 0) << out;
  // Another CA's robot does not chain to this CA.
  EXPECT_NE(sh("openssl verify -CAfile " + (s.real / "ca.pem").string() + " " + (s.other / "robot3/cert.pem").string(), &out), 0) << out;
  EXPECT_EQ(sh("openssl x509 -noout -subject -nameopt RFC2253 -in " + (r1 / "cert.pem").string(), &out), 0);
  EXPECT_NE(out.find("CN=robot1,O=testswarm"), std::string::npos) << out;
  for (const fs::path& doc : std::vector<fs::path>{s.real / "governance.p7s", r1 / "permissions.p7s"}) {
    EXPECT_EQ(sh("openssl smime -verify -in " + doc.string() + " -CAfile " + (s.real / "ca.pem").string() + " -out /dev/null", &out), 0)
        << doc << ": " << out;
  }
  const std::string perm = slurp(r1 / "permissions.xml");
  EXPECT_NE(perm.find("<subject_name>CN=robot1,O=testswarm</subject_name>"), std::string::npos);
  EXPECT_NE(perm.find("<publish>\n          <topics><topic>frame/*</topic></topics>\n          <partitions><partition>robot1</partition></partitions>"),
            std::string::npos) << perm;
  EXPECT_NE(slurp(s.real / "governance.xml").find("<allow_unauthenticated_participants>false"), std::string::npos);

  // Refusals: an existing CA is never replaced, an existing robot neither; no CA; bad name.
  const std::string ca_before = slurp(s.real / "ca.pem");
  EXPECT_EQ(sh(kFrame + " security init --dir " + s.real.string(), &out), 2) << out;
  EXPECT_NE(out.find("refusing to replace"), std::string::npos) << out;
  EXPECT_EQ(slurp(s.real / "ca.pem"), ca_before);
  EXPECT_EQ(sh(kFrame + " security add-robot robot1 --dir " + s.real.string(), &out), 2) << out;
  EXPECT_EQ(sh(kFrame + " security add-robot robot9 --dir " + (s.root / "nothing").string(), &out), 2) << out;
  EXPECT_NE(out.find("holds no swarm CA"), std::string::npos) << out;
  EXPECT_EQ(sh(kFrame + " security add-robot 'robot*' --dir " + s.real.string(), &out), 2) << out;
  // Nothing half-made is left behind by the refusals.
  for (const auto& e : fs::directory_iterator(s.real))
    EXPECT_EQ(e.path().filename().string().rfind(".frame-security", 0), std::string::npos) << e.path();
  EXPECT_FALSE(fs::exists(s.real / "robot9"));
}

TEST(SecurityConfig, PrintedKeysParseAndAMissingFileIsNamed) {
  const Swarms& s = swarms();
  ASSERT_EQ(s.error, "");
  const std::string keys = slurp(s.real / "robot1" / "security.yaml");
  const frame::DaemonConfig c = frame::parse_config("robot_id: robot1\n" + keys, "robot1.yaml");
  EXPECT_TRUE(c.transport.security.enabled);
  EXPECT_EQ(c.transport.security.certificate, (s.real / "robot1" / "cert.pem").string());
  EXPECT_EQ(c.transport.robot_id, "robot1");

  std::string broken = keys;
  const std::string cert = (s.real / "robot1" / "cert.pem").string();
  broken.replace(broken.find(cert), cert.size(), (s.root / "missing.pem").string());
  try {
    frame::parse_config("robot_id: robot1\n" + broken, "robot1.yaml");
    FAIL() << "a missing certificate was accepted";
  } catch (const frame::ConfigError& e) {
    EXPECT_EQ(e.key(), "security.certificate");
    EXPECT_NE(std::string(e.what()).find("missing.pem"), std::string::npos) << e.what();
  }
  // Disabled: the paths are not needed.
  EXPECT_NO_THROW(frame::parse_config("security:\n  enabled: false\n  certificate: /nonexistent\n", "x.yaml"));
}

// ---- secured transports -------------------------------------------------------------------

// A secured transport that could not hold its promises is refused before any socket exists.
TEST(SecurityTransport, RefusesWhatItCannotSecure) {
  const Swarms& s = swarms();
  ASSERT_EQ(s.error, "");
  auto refused = [](TransportConfig c, const std::string& expect) {
    for (const char* backend : {"fastdds", "cyclonedds"}) {
      c.backend = backend;
      try {
        make_transport(c);
        ADD_FAILURE() << backend << " accepted a config that should fail with: " << expect;
      } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << backend << ": " << e.what();
      }
    }
  };
  const TransportConfig good = secured("fastdds", test_domain(71), "robot1", s.robot(s.real, "robot1"));
  TransportConfig c = good;
  c.security.private_key = (s.root / "missing.pem").string();
  refused(c, "security.private_key: " + c.security.private_key + ": no such file");
  c = good;
  c.swarm_robots.clear();
  refused(c, "swarm.robots is empty");
  c = good;
  c.swarm_robots.push_back("robot*");
  refused(c, "partition wildcard");
  c = good;
  c.domain_id = 231;
  refused(c, "outside 0..230");
}


struct Pair {
  const char* parent;  // robot1, in this process
  const char* peer;    // robot2, in another
  bool exchange;       // what Debian's vendors do (README "Securing a swarm")
};
// Attempts, each with new participants, for a pair that should exchange: under CPU load a
// handshake that Cyclone 0.10 begins with Fast DDS 2.9.1 sometimes never completes,
// whatever FRAME does (README "Securing a swarm": Cyclone packs its encrypted ACKNACK ahead
// of the final handshake message, Fast DDS never acts on that message, and neither
// resends). A fault of FRAME's fails every attempt; a same-vendor pair gets one.
int attempts_for(const Pair& p) { return p.exchange && std::string(p.parent) != p.peer ? 3 : 1; }
void PrintTo(const Pair& p, std::ostream* os) { *os << p.parent << " robot1, " << p.peer << " robot2"; }
class SecuredPair : public ::testing::TestWithParam<Pair> {};

// robot1 here, robot2 in another process: both read each other's batch and result.
// Mixed vendors: the participant whose (security-adjusted, i.e. certificate-subject
// derived) GUID decides begins the handshake, here robot2. Cyclone beginning works; Fast
// DDS 2.9.1 beginning does not (it offers DH+MODP-2048-256 and Cyclone 0.10 answers
// "Begin handshake reply failed: Failed to convert octet sequence to ASN1 integer"), so
// cyclonedds robot1 / fastdds robot2 exchange nothing, in either direction, ever: that is
// asserted, the three other pairs being the proof that the same test can see an exchange.
TEST_P(SecuredPair, ExchangeDescriptorsAndResults) {
  const Swarms& s = swarms();
  ASSERT_EQ(s.error, "");
  const Files f2 = s.robot(s.real, "robot2");
  constexpr double kPeerSeconds = 10.0;  // discovery takes < 1 s unloaded; margin for a loaded machine
  const int attempts = attempts_for(GetParam());
  for (int attempt = 1; attempt <= attempts; ++attempt) {
    const int domain = test_domain(11 + attempt);
    const auto t0 = std::chrono::steady_clock::now();
    Collector got;
    auto t = make_transport(secured(GetParam().parent, domain, "robot1", s.robot(s.real, "robot1")));
    t->start(got.handlers());
    Peer peer(GetParam().peer, domain, "robot2", &f2, {"robot2"}, kPeerSeconds);
    double first_s = -1;
    const bool ok = publish_until(*t, "robot1", kPeerSeconds, [&] {
      if (first_s < 0 && has(got, "robot2"))
        first_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::lock_guard<std::mutex> l(got.m);
      bool d = false, m = false;
      for (const auto& x : got.descriptors) d = d || (x.robot_id == "robot2" && x.keyframes.size() == 3);
      for (const auto& x : got.merges) m = m || x.robot_id == "robot2";
      return d && m;
    });
    // Keep publishing until the peer ends, so that it sees ours too.
    const double left = kPeerSeconds - std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    publish_until(*t, "robot1", left + 0.5, [] { return false; });
    const std::string out = peer.output();
    EXPECT_TRUE(peer.ended()) << out;
    t->stop();
    if (!GetParam().exchange) {
      EXPECT_FALSE(has(got, "robot2")) << "the vendors now interoperate here: update README and this test";
      EXPECT_FALSE(peer.got_anything()) << out;
      EXPECT_NE(out.find("started"), std::string::npos) << out;
      return;
    }
    const bool both = ok && peer.got("descriptors robot1") && peer.got("merge robot1");
    std::printf("[ figure ] secured %s <- %s, attempt %d of %d: %s, first sample %.2f s after start\n",
                GetParam().parent, GetParam().peer, attempt, attempts, both ? "exchanged" : "nothing exchanged", first_s);
    if (both) return;
    if (attempt == attempts) {
      EXPECT_TRUE(ok) << GetParam().parent << " robot1 got nothing of " << GetParam().peer << " robot2; peer: " << out;
      EXPECT_TRUE(peer.got("descriptors robot1")) << out;
      EXPECT_TRUE(peer.got("merge robot1")) << out;
    }
  }
}

// A secured swarm merges: robot1's daemon here, robot2's in another process, each on its
// vendor; the transform is checked against the simulation's ground truth on both sides.
// The mixed pair gets attempts_for() attempts.
class SecuredDaemons : public ::testing::TestWithParam<Pair> {};
TEST_P(SecuredDaemons, TwoRobotsMerge) {
  const Swarms& s = swarms();
  ASSERT_EQ(s.error, "");
  const Files f2 = s.robot(s.real, "robot2");
  // The peer's simulation and both merges: 14-24 s in CI, 24-30 s with three busy loops.
  constexpr double kAttemptS = 45.0;
  const int attempts = attempts_for(GetParam());
  std::optional<frame::sim::SimOutput> simout;
  SecuredMerge m;
  std::string out;
  for (int attempt = 1; attempt <= attempts && !m.merged; ++attempt) {
    const int domain = test_domain(61 + attempt);
    // The peer simulates the same (seeded) world meanwhile.
    Peer peer(GetParam().peer, domain, "robot2", &f2, {}, kAttemptS, false, "mode=daemon");
    if (!simout) simout = secured_swarm_sim();
    ASSERT_EQ(simout->robots[0].name, "robot1");
    ASSERT_EQ(simout->robots[1].name, "robot2");
    m = run_secured_daemon(*simout, 0, secured(GetParam().parent, domain, "robot1", s.robot(s.real, "robot1")),
                           kAttemptS, 3.0);
    out = peer.output();
    EXPECT_TRUE(peer.ended()) << out;
    std::printf("[ figure ] secured %s robot1 <- %s robot2, attempt %d of %d: merged %d after %.1f s, %.3f m %.3f deg; peer: %s",
                GetParam().parent, GetParam().peer, attempt, attempts, m.merged, m.seconds, m.t_err_m, m.r_err_deg,
                out.c_str());
  }
  EXPECT_TRUE(m.merged) << "robot1 did not merge in " << attempts << " attempt(s); peer: " << out;
  EXPECT_EQ(m.peer, "robot2");
  EXPECT_LT(m.t_err_m, 0.10);
  EXPECT_LT(m.r_err_deg, 0.5);
  EXPECT_NE(out.find("merged robot2 <- robot1"), std::string::npos) << out;
  EXPECT_NE(out.find("accurate"), std::string::npos) << out;
}

INSTANTIATE_TEST_SUITE_P(Vendors, SecuredPair,
                         ::testing::Values(Pair{"fastdds", "fastdds", true}, Pair{"cyclonedds", "cyclonedds", true},
                                           Pair{"fastdds", "cyclonedds", true},
                                           Pair{"cyclonedds", "fastdds", false}),
                         [](const auto& i) { return std::string(i.param.parent) + "_" + i.param.peer; });
// The pairs that authenticate (see ExchangeDescriptorsAndResults for the one that does not).
INSTANTIATE_TEST_SUITE_P(Vendors, SecuredDaemons,
                         ::testing::Values(Pair{"fastdds", "fastdds", true}, Pair{"cyclonedds", "cyclonedds", true},
                                           Pair{"fastdds", "cyclonedds", true}),
                         [](const auto& i) { return std::string(i.param.parent) + "_" + i.param.peer; });

class SecuredSwarm : public ::testing::TestWithParam<const char*> {};

// robot1 (here) publishes; robot2 is the control that must read it. A raw Fast DDS
// participant without credentials that reads every partition, and robot3 of another CA,
// read none of it; what they publish (claiming robot3) reaches neither robot1 nor robot2.
TEST_P(SecuredSwarm, StrangersReadNothingAndInjectNothing) {
  const Swarms& s = swarms();
  ASSERT_EQ(s.error, "");
  const int domain = test_domain(23);
  const std::string backend = GetParam();
  Collector got;
  auto t = make_transport(secured(backend, domain, "robot1", s.robot(s.real, "robot1")));
  t->start(got.handlers());
  const Files f2 = s.robot(s.real, "robot2"), f3 = s.robot(s.other, "robot3");
  Peer control(backend, domain, "robot2", &f2, {"robot2"}, 12.0);
  Peer raw("fastdds", domain, "robot3", nullptr, {"robot3"}, 12.0, /*raw=*/true);
  Peer other_ca(backend, domain, "robot3", &f3, {"robot3"}, 12.0);
  publish_until(*t, "robot1", 13.0, [] { return false; });
  EXPECT_TRUE(control.got("descriptors robot1")) << control.output();
  EXPECT_TRUE(has(got, "robot2")) << "the control robot2 was not heard";
  EXPECT_NE(raw.output().find("started"), std::string::npos) << raw.output();
  EXPECT_FALSE(raw.got_anything()) << "no credentials: " << raw.output();
  EXPECT_NE(other_ca.output().find("started"), std::string::npos) << other_ca.output();
  EXPECT_FALSE(other_ca.got_anything()) << "another CA: " << other_ca.output();
  EXPECT_FALSE(has(got, "robot3")) << "a stranger's message was delivered";
  EXPECT_FALSE(control.got("merge robot3")) << control.output();
  t->stop();
}

// robot2, certified, publishes batches and results claiming robot1 (and its own): robot3
// gets robot2's own, none as robot1, and counts the drops. A robot2 configured as robot1
// cannot even create its writers (its permissions); one that signed itself permissions
// with another CA is rejected by the others (it reaches nobody).
TEST_P(SecuredSwarm, ARobotCannotSpeakForAnother) {
  const Swarms& s = swarms();
  ASSERT_EQ(s.error, "");
  const int domain = test_domain(37);
  const std::string backend = GetParam();

  auto as_robot1 = make_transport(secured(backend, domain, "robot1", s.robot(s.real, "robot2")));
  try {
    as_robot1->start(Handlers{});
    ADD_FAILURE() << "robot2's certificate created writers in partition robot1";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("partition robot1"), std::string::npos) << e.what();
  }
  as_robot1.reset();

  Collector got;
  TransportConfig c3 = secured(backend, domain, "robot3", s.robot(s.real, "robot3"));
  auto t = make_transport(c3);
  t->start(got.handlers());
  const Files f2 = s.robot(s.real, "robot2"), forged = s.forged_robot2();
  Peer liar(backend, domain, "robot2", &f2, {"robot1", "robot2"}, 10.0);
  Peer forger(backend, domain, "robot1", &forged, {"robot1"}, 10.0);
  const bool heard = got.wait([&] {
    for (const auto& x : got.descriptors) if (x.robot_id == "robot2") return true;
    return false;
  }, 15.0);
  liar.output();
  forger.output();
  EXPECT_TRUE(heard) << "robot2's own messages never arrived: " << liar.output();
  EXPECT_FALSE(has(got, "robot1")) << "a message claiming robot1 was delivered";
  EXPECT_GT(c3.security.counters->identity_mismatch.load(), 0u)
      << "the claims never arrived at all: the check was not exercised";
  EXPECT_NE(forger.output().find("started"), std::string::npos)
      << "the forger must get past its own checks for this to test the others': " << forger.output();
  t->stop();
}

// The latency security adds: from starting the other robot's process to the first of its
// samples here, with and without security (printed for README "Securing a swarm").
TEST(SecurityCost, FirstSampleWithAndWithoutSecurity) {
  const Swarms& s = swarms();
  ASSERT_EQ(s.error, "");
  for (const std::string backend : {"fastdds", "cyclonedds"}) {
    for (const bool secure : {false, true}) {
      const int domain = test_domain(secure ? 51 : 53);
      TransportConfig c = secured(backend, domain, "robot1", s.robot(s.real, "robot1"));
      c.security.enabled = secure;
      Collector got;
      auto t = make_transport(c);
      t->start(got.handlers());
      const Files f2 = s.robot(s.real, "robot2");
      const auto t0 = std::chrono::steady_clock::now();
      Peer peer(backend, domain, "robot2", secure ? &f2 : nullptr, {"robot2"}, 5.0);
      const bool ok = got.wait([&] {
        for (const auto& x : got.descriptors) if (x.robot_id == "robot2") return true;
        return false;
      }, 5.0);
      const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      EXPECT_TRUE(ok) << backend << (secure ? " secured" : " plain") << ": " << peer.output();
      std::printf("[ figure ] %s %s: first DescriptorBatch %.3f s after starting the peer process\n",
                  backend.c_str(), secure ? "secured" : "plain  ", dt);
      peer.output();
      t->stop();
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Vendors, SecuredSwarm, ::testing::Values("fastdds", "cyclonedds"),
                         [](const auto& i) { return std::string(i.param); });

}  // namespace
