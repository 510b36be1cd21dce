// `frame echo TOPIC`: a topic's samples, live, one JSON object a line, as one more read-only
// participant of the swarm (loopback unless --config says otherwise). Samples are
// summarised, not dumped: a descriptor batch is its robot, keyframe ids and bytes (not 960
// floats a keyframe), a sphere chunk its sizes and crc, a result its transform in the one
// shape of daemon/transform_json.hpp. Every line says whether the sample passes
// transport/validate.hpp (what a daemon would do with it) and which participant sent it.
#include "daemon/commands.hpp"
#include "daemon/network_program.hpp"

#include "core/io/sequence.hpp"
#include "daemon/peers.hpp"
#include "daemon/transform_json.hpp"
#include "transport/submap_codec.hpp"
#include "transport/topics.hpp"
#include "transport/validate.hpp"

#include <nlohmann/json.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <memory>
#include <mutex>
#include <thread>

namespace frame::cli {

namespace {

using json = nlohmann::json;
namespace tp = frame::transport;

enum class Topic { descriptors, status, submap_request, submap_reply, merge_result, keyframes };

struct TopicName {
  Topic topic;
  const char* name;
};
constexpr TopicName kTopics[] = {
    {Topic::descriptors, tp::kTopicDescriptors},       {Topic::status, tp::kTopicStatus},
    {Topic::submap_request, tp::kTopicSubmapRequest}, {Topic::submap_reply, tp::kTopicSubmapReply},
    {Topic::merge_result, tp::kTopicMergeResult},     {Topic::keyframes, tp::kTopicKeyframes}};

// "frame/descriptors" or "descriptors".
std::optional<Topic> parse_topic(const std::string& s) {
  for (const auto& t : kTopics)
    if (s == t.name || "frame/" + s == t.name) return t.topic;
  return std::nullopt;
}

std::string topic_list() {
  std::string out;
  for (const auto& t : kTopics) out += (out.empty() ? "" : ", ") + std::string(t.name);
  return out;
}

const char* topic_name(Topic t) {
  for (const auto& x : kTopics)
    if (x.topic == t) return x.name;
  return "?";
}

json check_json(const std::optional<tp::WireRejection>& r) {
  if (!r) return true;
  return tp::describe(*r);
}

// A pose from the wire is shown as sent: its 3x4 rows, then 0 0 0 1, without pose_problem's
// verdict (that is "valid"); a NaN prints as null.
json pose_json(const tp::Pose12& p) {
  json m = json::array();
  for (int r = 0; r < 3; ++r) m.push_back({p[4 * r], p[4 * r + 1], p[4 * r + 2], p[4 * r + 3]});
  m.push_back({0.0, 0.0, 0.0, 1.0});
  return m;
}

json summary(const tp::DescriptorBatch& m) {
  json ids = json::array();
  size_t q = 0;
  for (const auto& k : m.keyframes) {
    ids.push_back(k.keyframe);
    q = std::max(q, k.q_codes.size());
  }
  return {{"robot", m.robot_id}, {"batch", m.batch},     {"backend", m.backend}, {"keyframes", m.keyframes.size()},
          {"ids", ids},          {"q_codes", q},         {"bytes", tp::wire_bytes(m)},
          {"valid", check_json(tp::validate(m))}};
}

json summary(const tp::Status& m) {
  char inst[32];
  std::snprintf(inst, sizeof inst, "%016llx", static_cast<unsigned long long>(m.instance));
  return {{"robot", m.robot_id},         {"version", m.version},     {"backend", m.descriptor_backend},
          {"keyframes", m.keyframes},    {"map_points", m.map_points}, {"instance", inst},
          {"stamp", m.stamp},            {"valid", check_json(tp::validate(m))}};
}

json summary(const tp::SubmapRequest& m) {
  return {{"requester", m.requester}, {"responder", m.responder}, {"request_id", m.request_id},
          {"keyframe", m.keyframe},   {"radius_m", m.radius},     {"valid", check_json(tp::validate(m))}};
}

json summary(const tp::SubmapChunk& m) {
  char crc[16];
  std::snprintf(crc, sizeof crc, "%08x", m.crc32);
  const auto problem = tp::validate(m);
  // Points as the requester would decode them (the payload is coded: transport/submap_codec.hpp);
  // a chunk that fails validation is not decoded.
  json points = nullptr, payload_error = nullptr;
  if (!problem) {
    const tp::DecodedChunk d = tp::decode_chunk_payload(m.xyz, m.total_points, m.total_points);
    if (d.error)
      payload_error = {{"check", tp::to_string(d.error->check)}, {"value", d.error->value}, {"limit", d.error->limit}};
    else
      points = d.xyz.size() / 3;
  }
  return {{"requester", m.requester},
          {"responder", m.responder},
          {"request_id", m.request_id},
          {"chunk", m.chunk},
          {"chunk_count", m.chunk_count},
          {"total_points", m.total_points},
          {"points", points},
          {"payload_error", payload_error},
          {"bytes", tp::wire_bytes(m)},
          {"center", m.center},
          {"scale_m", m.scale},
          {"crc32", crc},
          {"crc_ok", tp::chunk_crc32(m.xyz) == m.crc32},
          {"valid", check_json(problem)}};
}

json summary(const tp::MergeResultMsg& m) {
  const auto problem = tp::validate(m);
  // The one transform shape; a transform that fails validation is shown as sent.
  json T = problem ? pose_json(m.T_own_peer) : daemon::transform_json(daemon::from_pose12(m.T_own_peer));
  return {{"robot", m.robot_id},
          {"peer", m.peer_id},
          {"status", m.status},
          {"T_own_peer", T},
          {"own_keyframe", m.own_keyframe},
          {"peer_keyframe", m.peer_keyframe},
          {"fitness", m.fitness},
          {"rmse_m", m.rmse_m},
          {"inlier_ratio", m.inlier_ratio},
          {"min_eigenvalue", m.min_eigenvalue},
          {"stamp", m.stamp},
          {"via", m.via},
          {"valid", check_json(problem)}};
}

json summary(const tp::KeyframeMsg& m) {
  return {{"robot", m.robot_id},  {"keyframe", m.keyframe},        {"pose", pose_json(m.pose)},
          {"stamp", m.stamp},     {"points", m.xyz.size() / 3},    {"bytes", m.xyz.size() * sizeof(float)},
          {"valid", check_json(tp::validate(m))}};
}

struct EchoOptions {
  std::string topic;
  long count = 0;        // 0: until --timeout or Ctrl-C
  double timeout_s = 0;  // 0: none
};

std::atomic<bool> g_interrupted{false};
extern "C" void on_interrupt(int) { g_interrupted = true; }

int run_echo(const NetOptions& net, const EchoOptions& e, CLI::App* cmd) {
  const auto topic = parse_topic(e.topic);
  if (!topic) throw InputError("TOPIC: \"" + e.topic + "\" is not a FRAME topic (" + topic_list() + ")");
  tp::TransportConfig config = transport_config(net, cmd);
  config.participant_name = "frame-echo";
  config.subscribe_keyframes = *topic == Topic::keyframes;

  std::mutex mutex;
  std::condition_variable cv;
  long printed = 0;
  const auto t0 = std::chrono::steady_clock::now();
  // Handlers run on the transport's one delivery thread; the mutex orders them with main.
  auto emit = [&](json body, const tp::Origin& o) {
    std::lock_guard<std::mutex> lock(mutex);
    if (e.count > 0 && printed >= e.count) return;
    json line;
    line["topic"] = topic_name(*topic);
    line["t_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    line["from"] = o.participant;
    line.update(body);
    std::cout << line.dump() << std::endl;
    ++printed;
    cv.notify_all();
  };
  tp::Handlers h;
  switch (*topic) {
    case Topic::descriptors: h.on_descriptors = [&](const tp::DescriptorBatch& m, const tp::Origin& o) { emit(summary(m), o); }; break;
    case Topic::status: h.on_status = [&](const tp::Status& m, const tp::Origin& o) { emit(summary(m), o); }; break;
    case Topic::submap_request: h.on_submap_request = [&](const tp::SubmapRequest& m, const tp::Origin& o) { emit(summary(m), o); }; break;
    case Topic::submap_reply: h.on_submap_chunk = [&](const tp::SubmapChunk& m, const tp::Origin& o) { emit(summary(m), o); }; break;
    case Topic::merge_result: h.on_merge_result = [&](const tp::MergeResultMsg& m, const tp::Origin& o) { emit(summary(m), o); }; break;
    case Topic::keyframes: h.on_keyframe = [&](const tp::KeyframeMsg& m, const tp::Origin& o) { emit(summary(m), o); }; break;
  }
  auto transport = tp::make_transport(config);
  std::signal(SIGINT, on_interrupt);
  std::signal(SIGTERM, on_interrupt);
  transport->start(h);
  std::fprintf(stderr, "frame echo: %s on %s; %s\n", topic_name(*topic), describe_network(config).c_str(),
               e.count > 0 ? ("until " + std::to_string(e.count) + " samples").c_str() : "until Ctrl-C");
  bool enough = false;
  {
    std::unique_lock<std::mutex> lock(mutex);
    while (!g_interrupted) {
      if (e.count > 0 && printed >= e.count) {
        enough = true;
        break;
      }
      if (e.timeout_s > 0 &&
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >= e.timeout_s)
        break;
      cv.wait_for(lock, std::chrono::milliseconds(100));
    }
  }
  transport->stop();
  std::signal(SIGINT, SIG_DFL);
  std::signal(SIGTERM, SIG_DFL);
  if (e.count > 0 && !enough && !g_interrupted) {
    std::fprintf(stderr, "frame echo: %ld of %ld samples of %s within --timeout %.1f s\n", printed, e.count,
                 topic_name(*topic), e.timeout_s);
    return kExitRuntime;
  }
  return kExitOk;
}

}  // namespace

void add_echo_command(CLI::App& app, Status& status) {
  auto net = std::make_shared<NetOptions>();
  auto opt = std::make_shared<EchoOptions>();
  auto* cmd = app.add_subcommand("echo", network_command_help("echo"));
  cmd->add_option("topic", opt->topic, "One of " + topic_list() + " (the frame/ may be left out)")->required();
  add_net_options(cmd, *net, false);
  cmd->add_option("--count,-n", opt->count, "Stop after this many samples (0: no limit)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--timeout", opt->timeout_s, "Stop after this many seconds (0: no limit)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->callback([&status, net, opt, cmd] {
    status.exit_code = run_guarded("echo", [&] { return run_echo(*net, *opt, cmd); });
  });
}

}  // namespace frame::cli
