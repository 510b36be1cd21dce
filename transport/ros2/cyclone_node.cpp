// Cyclone DDS side of ros2::Node: its own participant on the ROS 2 domain, the types of
// idl/ros2/ros2_msgs.idl as idlc generates them (build/idl/ros2/cyclone; their descriptors
// carry ROS 2's type names). The domain is configured as the FRAME backend configures its
// own (cyclone_config_xml: the interfaces, default lo). Cyclone allows one configuration a
// domain id in a process: when the FRAME transport already created this domain (same id,
// Cyclone), the node joins it; so the bridge starts after the daemon.
#include "transport/ros2/node.hpp"

#include <cstring>
#include <map>
#include <mutex>
#include <shared_mutex>
#include <stdexcept>

#include <dds/dds.h>

#include "ros2_msgs.h"
#include "transport/cyclone/cyclone_transport.hpp"
#include "transport/cyclone/take_all.hpp"
#include "transport/transport.hpp"

namespace frame::transport::ros2 {

std::unique_ptr<Node> make_cyclone_node(const NodeConfig& config);
std::vector<std::string> cyclone_type_names();

namespace {

using CCloud = sensor_msgs_msg_dds__PointCloud2_;
using COdom = nav_msgs_msg_dds__Odometry_;
using CPose = geometry_msgs_msg_dds__PoseStamped_;
using CTf = tf2_msgs_msg_dds__TFMessage_;

char* cstr(const std::string& s) { return const_cast<char*>(s.c_str()); }
std::string str(const char* s) { return s ? std::string(s) : std::string(); }

void to_c(const Header& h, std_msgs_msg_dds__Header_& d) {
  d.stamp_.sec_ = h.stamp.sec;
  d.stamp_.nanosec_ = h.stamp.nanosec;
  d.frame_id_ = cstr(h.frame_id);
}
Header from_c(const std_msgs_msg_dds__Header_& d) { return Header{Time{d.stamp_.sec_, d.stamp_.nanosec_}, str(d.frame_id_)}; }
template <class V>
void vec_to(const Vec3& v, V& d) { d.x_ = v.x; d.y_ = v.y; d.z_ = v.z; }
template <class V>
Vec3 vec_from(const V& d) { return Vec3{d.x_, d.y_, d.z_}; }
void to_c(const Quat& q, geometry_msgs_msg_dds__Quaternion_& d) { d.x_ = q.x; d.y_ = q.y; d.z_ = q.z; d.w_ = q.w; }
Quat quat_from(const geometry_msgs_msg_dds__Quaternion_& d) { return Quat{d.x_, d.y_, d.z_, d.w_}; }
void to_c(const PoseMsg& p, geometry_msgs_msg_dds__Pose_& d) { vec_to(p.position, d.position_); to_c(p.orientation, d.orientation_); }
PoseMsg from_c(const geometry_msgs_msg_dds__Pose_& d) { return PoseMsg{vec_from(d.position_), quat_from(d.orientation_)}; }

// Samples to write point into the plain message (and `keep`): nothing is copied twice.
struct CloudOut {
  CCloud c{};
  std::vector<sensor_msgs_msg_dds__PointField_> fields;
};
void to_c(const PointCloud2& m, CloudOut& o) {
  to_c(m.header, o.c.header_);
  o.c.height_ = m.height;
  o.c.width_ = m.width;
  o.fields.resize(m.fields.size());
  for (size_t i = 0; i < m.fields.size(); ++i)
    o.fields[i] = {cstr(m.fields[i].name), m.fields[i].offset, m.fields[i].datatype, m.fields[i].count};
  o.c.fields_._maximum = o.c.fields_._length = static_cast<uint32_t>(o.fields.size());
  o.c.fields_._buffer = o.fields.data();
  o.c.fields_._release = false;
  o.c.is_bigendian_ = m.is_bigendian;
  o.c.point_step_ = m.point_step;
  o.c.row_step_ = m.row_step;
  o.c.data_._maximum = o.c.data_._length = static_cast<uint32_t>(m.data.size());
  o.c.data_._buffer = const_cast<uint8_t*>(m.data.data());
  o.c.data_._release = false;
  o.c.is_dense_ = m.is_dense;
}
PointCloud2 from_c(const CCloud& c) {
  PointCloud2 m;
  m.header = from_c(c.header_);
  m.height = c.height_;
  m.width = c.width_;
  m.fields.reserve(c.fields_._length);
  for (uint32_t i = 0; i < c.fields_._length; ++i) {
    const auto& f = c.fields_._buffer[i];
    m.fields.push_back({str(f.name_), f.offset_, f.datatype_, f.count_});
  }
  m.is_bigendian = c.is_bigendian_;
  m.point_step = c.point_step_;
  m.row_step = c.row_step_;
  if (c.data_._length) m.data.assign(c.data_._buffer, c.data_._buffer + c.data_._length);
  m.is_dense = c.is_dense_;
  return m;
}

void to_c(const Odometry& m, COdom& d) {
  to_c(m.header, d.header_);
  d.child_frame_id_ = cstr(m.child_frame_id);
  to_c(m.pose, d.pose_.pose_);
  std::memcpy(d.pose_.covariance_, m.pose_covariance.data(), sizeof d.pose_.covariance_);
  vec_to(m.linear, d.twist_.twist_.linear_);
  vec_to(m.angular, d.twist_.twist_.angular_);
  std::memcpy(d.twist_.covariance_, m.twist_covariance.data(), sizeof d.twist_.covariance_);
}
Odometry from_c(const COdom& d) {
  Odometry m;
  m.header = from_c(d.header_);
  m.child_frame_id = str(d.child_frame_id_);
  m.pose = from_c(d.pose_.pose_);
  std::memcpy(m.pose_covariance.data(), d.pose_.covariance_, sizeof d.pose_.covariance_);
  m.linear = vec_from(d.twist_.twist_.linear_);
  m.angular = vec_from(d.twist_.twist_.angular_);
  std::memcpy(m.twist_covariance.data(), d.twist_.covariance_, sizeof d.twist_.covariance_);
  return m;
}
void to_c(const PoseStamped& m, CPose& d) { to_c(m.header, d.header_); to_c(m.pose, d.pose_); }
PoseStamped from_c(const CPose& d) { return PoseStamped{from_c(d.header_), from_c(d.pose_)}; }

struct TfOut {
  CTf c{};
  std::vector<geometry_msgs_msg_dds__TransformStamped_> items;
};
void to_c(const TFMessage& m, TfOut& o) {
  o.items.resize(m.transforms.size());
  for (size_t i = 0; i < m.transforms.size(); ++i) {
    const auto& t = m.transforms[i];
    auto& x = o.items[i];
    to_c(t.header, x.header_);
    x.child_frame_id_ = cstr(t.child_frame_id);
    vec_to(t.translation, x.transform_.translation_);
    to_c(t.rotation, x.transform_.rotation_);
  }
  o.c.transforms_._maximum = o.c.transforms_._length = static_cast<uint32_t>(o.items.size());
  o.c.transforms_._buffer = o.items.data();
  o.c.transforms_._release = false;
}
TFMessage from_c(const CTf& c) {
  TFMessage m;
  m.transforms.reserve(c.transforms_._length);
  for (uint32_t i = 0; i < c.transforms_._length; ++i) {
    const auto& x = c.transforms_._buffer[i];
    m.transforms.push_back({from_c(x.header_), str(x.child_frame_id_), vec_from(x.transform_.translation_),
                            quat_from(x.transform_.rotation_)});
  }
  return m;
}

template <class Msg> struct Traits;
template <> struct Traits<PointCloud2> { using C = CCloud; static const dds_topic_descriptor_t* desc() { return &sensor_msgs_msg_dds__PointCloud2__desc; } };
template <> struct Traits<Odometry> { using C = COdom; static const dds_topic_descriptor_t* desc() { return &nav_msgs_msg_dds__Odometry__desc; } };
template <> struct Traits<PoseStamped> { using C = CPose; static const dds_topic_descriptor_t* desc() { return &geometry_msgs_msg_dds__PoseStamped__desc; } };
template <> struct Traits<TFMessage> { using C = CTf; static const dds_topic_descriptor_t* desc() { return &tf2_msgs_msg_dds__TFMessage__desc; } };

dds_qos_t* make_qos(const Qos& t) {
  dds_qos_t* q = dds_create_qos();
  dds_qset_reliability(q, t.reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT, DDS_SECS(1));
  dds_qset_durability(q, t.transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  dds_qset_history(q, DDS_HISTORY_KEEP_LAST, std::max(1, t.depth));
  return q;
}

// Samples a dds_take: one loan a batch, on the listener thread's stack.
constexpr int kTakeBatch = 8;

struct ReaderCtxBase {
  virtual ~ReaderCtxBase() = default;
  dds_entity_t reader = 0;
  std::string topic;
  std::atomic<uint64_t>* faults = nullptr;
};

template <class Msg>
struct ReaderCtx final : ReaderCtxBase {
  std::function<void(Msg&&)> cb;
  static void on_data(dds_entity_t reader, void* arg) {
    auto* self = static_cast<ReaderCtx*>(arg);
    take_all<kTakeBatch>(
        reader,
        [self](const void* sample, const dds_sample_info_t& info) {
          if (info.valid_data) self->cb(from_c(*static_cast<const typename Traits<Msg>::C*>(sample)));
        },
        [self](const char*) { ++*self->faults; });
  }
};

class CycloneNode final : public Node {
 public:
  explicit CycloneNode(const NodeConfig& c) : config_(c) {
    TransportConfig tc;
    tc.domain_id = c.domain_id;
    tc.interfaces = c.interfaces;
    tc.shared_memory = c.shared_memory;
    const std::string xml = cyclone_config_xml(tc);  // throws on a bad interface
    const dds_entity_t d = dds_create_domain(static_cast<dds_domainid_t>(c.domain_id), xml.c_str());
    if (d >= 0) domain_ = d;
    else if (d != DDS_RETCODE_PRECONDITION_NOT_MET)  // not "exists already": a real failure
      throw std::runtime_error(std::string("ros2 cyclonedds: dds_create_domain: ") + dds_strretcode(d));
    dds_qos_t* pq = dds_create_qos();
    dds_qset_entity_name(pq, c.name.c_str());
    participant_ = dds_create_participant(static_cast<dds_domainid_t>(c.domain_id), pq, nullptr);
    dds_delete_qos(pq);
    if (participant_ < 0) {
      const dds_return_t rc = participant_;
      participant_ = 0;
      if (domain_) dds_delete(domain_);
      throw std::runtime_error(std::string("ros2 cyclonedds: dds_create_participant: ") + dds_strretcode(rc));
    }
  }
  ~CycloneNode() override { close(); }

  std::string backend() const override { return "cyclonedds"; }

  void subscribe(const std::string& t, const Qos& q, std::function<void(PointCloud2&&)> cb) override { add_reader<PointCloud2>(t, q, std::move(cb)); }
  void subscribe(const std::string& t, const Qos& q, std::function<void(Odometry&&)> cb) override { add_reader<Odometry>(t, q, std::move(cb)); }
  void subscribe(const std::string& t, const Qos& q, std::function<void(PoseStamped&&)> cb) override { add_reader<PoseStamped>(t, q, std::move(cb)); }
  void subscribe(const std::string& t, const Qos& q, std::function<void(TFMessage&&)> cb) override { add_reader<TFMessage>(t, q, std::move(cb)); }

  void advertise_cloud(const std::string& t, const Qos& q) override { add_writer<PointCloud2>(t, q); }
  void advertise_odometry(const std::string& t, const Qos& q) override { add_writer<Odometry>(t, q); }
  void advertise_pose(const std::string& t, const Qos& q) override { add_writer<PoseStamped>(t, q); }
  void advertise_tf(const std::string& t, const Qos& q) override { add_writer<TFMessage>(t, q); }

  void publish(const std::string& t, const PointCloud2& m) override {
    CloudOut o;
    to_c(m, o);
    write<PointCloud2>(t, &o.c);
  }
  void publish(const std::string& t, const Odometry& m) override {
    COdom o{};
    to_c(m, o);
    write<Odometry>(t, &o);
  }
  void publish(const std::string& t, const PoseStamped& m) override {
    CPose o{};
    to_c(m, o);
    write<PoseStamped>(t, &o);
  }
  void publish(const std::string& t, const TFMessage& m) override {
    TfOut o;
    to_c(m, o);
    write<TFMessage>(t, &o.c);
  }

  int matched_readers(const std::string& t) const override {
    std::shared_lock<std::shared_mutex> lock(mutex_);
    auto it = writers_.find(t);
    if (it == writers_.end()) return 0;
    dds_publication_matched_status_t s{};
    if (dds_get_publication_matched_status(it->second.writer, &s) < 0) return 0;
    return static_cast<int>(s.current_count);
  }
  int matched_writers(const std::string& t) const override {
    std::shared_lock<std::shared_mutex> lock(mutex_);
    int n = 0;
    for (const auto& r : readers_)
      if (r->topic == t) {
        dds_subscription_matched_status_t s{};
        if (dds_get_subscription_matched_status(r->reader, &s) >= 0) n += static_cast<int>(s.current_count);
      }
    return n;
  }
  NodeCounters counters() const override { return {faults_.load(), 0}; }

 private:
  struct WriterEntry {
    dds_entity_t writer = 0;
    const dds_topic_descriptor_t* desc = nullptr;
  };

  template <class Msg>
  dds_entity_t topic_of(const std::string& name) {
    const dds_topic_descriptor_t* desc = Traits<Msg>::desc();
    auto it = topics_.find(name);
    if (it != topics_.end()) {
      if (it->second.second != desc) throw std::logic_error("ros2 cyclonedds: topic " + name + " has another type");
      return it->second.first;
    }
    const dds_entity_t t = dds_create_topic(participant_, desc, name.c_str(), nullptr, nullptr);
    if (t < 0) throw std::runtime_error("ros2 cyclonedds: cannot create topic " + name + ": " + dds_strretcode(t));
    topics_[name] = {t, desc};
    return t;
  }

  template <class Msg>
  void add_reader(const std::string& name, const Qos& q, std::function<void(Msg&&)> cb) {
    std::unique_lock<std::shared_mutex> lock(mutex_);
    const dds_entity_t t = topic_of<Msg>(name);
    auto ctx = std::make_unique<ReaderCtx<Msg>>();
    ctx->cb = std::move(cb);
    ctx->topic = name;
    ctx->faults = &faults_;
    dds_listener_t* l = dds_create_listener(ctx.get());
    dds_lset_data_available(l, &ReaderCtx<Msg>::on_data);
    dds_qos_t* rq = make_qos(q);
    ctx->reader = dds_create_reader(participant_, t, rq, l);
    dds_delete_qos(rq);
    dds_delete_listener(l);
    if (ctx->reader < 0) throw std::runtime_error("ros2 cyclonedds: cannot create a reader of " + name + ": " + dds_strretcode(ctx->reader));
    readers_.push_back(std::move(ctx));
  }

  template <class Msg>
  void add_writer(const std::string& name, const Qos& q) {
    std::unique_lock<std::shared_mutex> lock(mutex_);
    if (writers_.count(name)) throw std::logic_error("ros2 cyclonedds: " + name + " is advertised already");
    const dds_entity_t t = topic_of<Msg>(name);
    dds_qos_t* wq = make_qos(q);
    const dds_entity_t w = dds_create_writer(participant_, t, wq, nullptr);
    dds_delete_qos(wq);
    if (w < 0) throw std::runtime_error("ros2 cyclonedds: cannot create a writer of " + name + ": " + dds_strretcode(w));
    writers_[name] = {w, Traits<Msg>::desc()};
  }

  template <class Msg>
  void write(const std::string& name, const void* sample) {
    std::shared_lock<std::shared_mutex> lock(mutex_);
    auto it = writers_.find(name);
    if (it == writers_.end() || it->second.desc != Traits<Msg>::desc())
      throw std::logic_error("ros2 cyclonedds: " + name + " is not advertised with this type");
    const dds_return_t rc = dds_write(it->second.writer, sample);
    if (rc < 0) throw std::runtime_error("ros2 cyclonedds: write on " + name + " failed: " + dds_strretcode(rc));
  }

  void close() {
    std::unique_lock<std::shared_mutex> lock(mutex_);
    if (participant_) {
      // Listeners off first: no callback runs into a context that is about to go.
      for (auto& r : readers_)
        if (r->reader > 0) dds_set_listener(r->reader, nullptr);
      dds_delete(participant_);
      participant_ = 0;
    }
    if (domain_) {
      dds_delete(domain_);
      domain_ = 0;
    }
    readers_.clear();
    writers_.clear();
    topics_.clear();
  }

  NodeConfig config_;
  mutable std::shared_mutex mutex_;
  dds_entity_t domain_ = 0;  // ours to delete, when we created it
  dds_entity_t participant_ = 0;
  std::map<std::string, std::pair<dds_entity_t, const dds_topic_descriptor_t*>> topics_;
  std::map<std::string, WriterEntry> writers_;
  std::vector<std::unique_ptr<ReaderCtxBase>> readers_;
  std::atomic<uint64_t> faults_{0};
};

}  // namespace

std::unique_ptr<Node> make_cyclone_node(const NodeConfig& config) { return std::make_unique<CycloneNode>(config); }

std::vector<std::string> cyclone_type_names() {
  return {Traits<PointCloud2>::desc()->m_typename, Traits<Odometry>::desc()->m_typename,
          Traits<PoseStamped>::desc()->m_typename, Traits<TFMessage>::desc()->m_typename};
}

}  // namespace frame::transport::ros2
