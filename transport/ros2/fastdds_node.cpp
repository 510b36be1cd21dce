// Fast DDS side of ros2::Node: its own DomainParticipant on the ROS 2 domain, the types of
// idl/ros2/ros2_msgs.idl as fastddsgen generates them (build/idl/ros2/fastdds), registered
// under ROS 2's type names. Transports as the FRAME backend's (transport/fastdds_participant.hpp).
#include "transport/ros2/node.hpp"

#include <map>
#include <mutex>
#include <shared_mutex>
#include <stdexcept>

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include "ros2_msgs.h"
#include "ros2_msgsPubSubTypes.h"
#include "transport/fastdds_participant.hpp"
#include "transport/net_util.hpp"

namespace frame::transport::ros2 {

std::unique_ptr<Node> make_fastdds_node(const NodeConfig& config);
std::vector<std::string> fastdds_type_names();

namespace {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
namespace bi = builtin_interfaces::msg::dds_;
namespace sm = sensor_msgs::msg::dds_;
namespace gm = geometry_msgs::msg::dds_;
namespace nm = nav_msgs::msg::dds_;
namespace tm = tf2_msgs::msg::dds_;

// ---- plain <-> generated (fastddsgen names the members pose_, twist_ and transform_ of
// geometry_msgs pose_m_, twist_m_, transform_m_: see idl/ros2/CMakeLists.txt) ----------

void to_idl(const Header& h, std_msgs::msg::dds_::Header_& d) {
  d.stamp_().sec_(h.stamp.sec);
  d.stamp_().nanosec_(h.stamp.nanosec);
  d.frame_id_(h.frame_id);
}
Header from_idl(const std_msgs::msg::dds_::Header_& d) {
  return Header{Time{d.stamp_().sec_(), d.stamp_().nanosec_()}, d.frame_id_()};
}
void to_idl(const Vec3& v, gm::Vector3_& d) { d.x_(v.x); d.y_(v.y); d.z_(v.z); }
void to_idl(const Vec3& v, gm::Point_& d) { d.x_(v.x); d.y_(v.y); d.z_(v.z); }
void to_idl(const Quat& q, gm::Quaternion_& d) { d.x_(q.x); d.y_(q.y); d.z_(q.z); d.w_(q.w); }
template <class V>
Vec3 vec_from(const V& d) { return Vec3{d.x_(), d.y_(), d.z_()}; }
Quat quat_from(const gm::Quaternion_& d) { return Quat{d.x_(), d.y_(), d.z_(), d.w_()}; }
void to_idl(const PoseMsg& p, gm::Pose_& d) { to_idl(p.position, d.position_()); to_idl(p.orientation, d.orientation_()); }
PoseMsg from_idl(const gm::Pose_& d) { return PoseMsg{vec_from(d.position_()), quat_from(d.orientation_())}; }

sm::PointCloud2_ to_idl(const PointCloud2& m) {
  sm::PointCloud2_ d;
  to_idl(m.header, d.header_());
  d.height_(m.height);
  d.width_(m.width);
  d.fields_().reserve(m.fields.size());
  for (const auto& f : m.fields) {
    sm::PointField_ x;
    x.name_(f.name);
    x.offset_(f.offset);
    x.datatype_(f.datatype);
    x.count_(f.count);
    d.fields_().push_back(std::move(x));
  }
  d.is_bigendian_(m.is_bigendian);
  d.point_step_(m.point_step);
  d.row_step_(m.row_step);
  d.data_(m.data);
  d.is_dense_(m.is_dense);
  return d;
}
PointCloud2 from_idl(sm::PointCloud2_&& d) {
  PointCloud2 m;
  m.header = from_idl(d.header_());
  m.height = d.height_();
  m.width = d.width_();
  m.fields.reserve(d.fields_().size());
  for (const auto& f : d.fields_()) m.fields.push_back({f.name_(), f.offset_(), f.datatype_(), f.count_()});
  m.is_bigendian = d.is_bigendian_();
  m.point_step = d.point_step_();
  m.row_step = d.row_step_();
  m.data = std::move(d.data_());
  m.is_dense = d.is_dense_();
  return m;
}

nm::Odometry_ to_idl(const Odometry& m) {
  nm::Odometry_ d;
  to_idl(m.header, d.header_());
  d.child_frame_id_(m.child_frame_id);
  to_idl(m.pose, d.pose_m_().pose_m_());
  d.pose_m_().covariance_(m.pose_covariance);
  to_idl(m.linear, d.twist_m_().twist_m_().linear_());
  to_idl(m.angular, d.twist_m_().twist_m_().angular_());
  d.twist_m_().covariance_(m.twist_covariance);
  return d;
}
Odometry from_idl(nm::Odometry_&& d) {
  Odometry m;
  m.header = from_idl(d.header_());
  m.child_frame_id = d.child_frame_id_();
  m.pose = from_idl(d.pose_m_().pose_m_());
  m.pose_covariance = d.pose_m_().covariance_();
  m.linear = vec_from(d.twist_m_().twist_m_().linear_());
  m.angular = vec_from(d.twist_m_().twist_m_().angular_());
  m.twist_covariance = d.twist_m_().covariance_();
  return m;
}

gm::PoseStamped_ to_idl(const PoseStamped& m) {
  gm::PoseStamped_ d;
  to_idl(m.header, d.header_());
  to_idl(m.pose, d.pose_m_());
  return d;
}
PoseStamped from_idl(gm::PoseStamped_&& d) { return PoseStamped{from_idl(d.header_()), from_idl(d.pose_m_())}; }

tm::TFMessage_ to_idl(const TFMessage& m) {
  tm::TFMessage_ d;
  for (const auto& t : m.transforms) {
    gm::TransformStamped_ x;
    to_idl(t.header, x.header_());
    x.child_frame_id_(t.child_frame_id);
    to_idl(t.translation, x.transform_m_().translation_());
    to_idl(t.rotation, x.transform_m_().rotation_());
    d.transforms_().push_back(std::move(x));
  }
  return d;
}
TFMessage from_idl(tm::TFMessage_&& d) {
  TFMessage m;
  m.transforms.reserve(d.transforms_().size());
  for (const auto& x : d.transforms_())
    m.transforms.push_back({from_idl(x.header_()), x.child_frame_id_(), vec_from(x.transform_m_().translation_()),
                            quat_from(x.transform_m_().rotation_())});
  return m;
}

template <class Msg> struct Traits;
template <> struct Traits<PointCloud2> { using Idl = sm::PointCloud2_; using Type = sm::PointCloud2_PubSubType; static constexpr const char* name = kTypePointCloud2; };
template <> struct Traits<Odometry> { using Idl = nm::Odometry_; using Type = nm::Odometry_PubSubType; static constexpr const char* name = kTypeOdometry; };
template <> struct Traits<PoseStamped> { using Idl = gm::PoseStamped_; using Type = gm::PoseStamped_PubSubType; static constexpr const char* name = kTypePoseStamped; };
template <> struct Traits<TFMessage> { using Idl = tm::TFMessage_; using Type = tm::TFMessage_PubSubType; static constexpr const char* name = kTypeTFMessage; };

// ---- what a payload claims, checked before the generated code allocates from it --------
// fastcdr bounds a sequence's length by one byte an element of what is left; a PointField
// or a TransformStamped is ~50 / ~150 bytes in memory, so a payload could make it allocate
// 50-150 times its size. Their minimal wire sizes bound them here.
constexpr uint32_t kMaxPointFields = 1024;
constexpr uint32_t kMinTransformWireBytes = 80;  // 2 strings (>= 5 B each, aligned) + 7 doubles

template <class Idl>
bool plausible(const rtps::SerializedPayload_t&) { return true; }
template <>
bool plausible<sm::PointCloud2_>(const rtps::SerializedPayload_t& p) {
  eprosima::fastcdr::FastBuffer buffer(reinterpret_cast<char*>(p.data), p.length);
  eprosima::fastcdr::Cdr cdr(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN, eprosima::fastcdr::Cdr::DDS_CDR);
  cdr.read_encapsulation();
  int32_t sec = 0;
  uint32_t nanosec = 0, height = 0, width = 0, fields = 0;
  std::string frame_id;
  cdr >> sec >> nanosec >> frame_id >> height >> width >> fields;
  return fields <= kMaxPointFields;
}
template <>
bool plausible<tm::TFMessage_>(const rtps::SerializedPayload_t& p) {
  eprosima::fastcdr::FastBuffer buffer(reinterpret_cast<char*>(p.data), p.length);
  eprosima::fastcdr::Cdr cdr(buffer, eprosima::fastcdr::Cdr::DEFAULT_ENDIAN, eprosima::fastcdr::Cdr::DDS_CDR);
  cdr.read_encapsulation();
  uint32_t n = 0;
  cdr >> n;
  return static_cast<uint64_t>(n) * kMinTransformWireBytes <= p.length;
}

struct Faults {
  std::atomic<uint64_t> receive{0}, implausible{0};
};

class ReaderBase : public dds::DataReaderListener {
 public:
  dds::DataReader* reader = nullptr;
};

template <class Msg>
class Reader final : public ReaderBase {
 public:
  using Idl = typename Traits<Msg>::Idl;
  Reader(std::function<void(Msg&&)> cb, Faults* f) : cb_(std::move(cb)), faults_(f) {}
  // Runs on a Fast DDS receive thread: take_each lets nothing escape.
  void on_data_available(dds::DataReader* r) override {
    take_each<Idl>(
        r, [this](Idl&& sample, const dds::SampleInfo&) { cb_(from_idl(std::move(sample))); },
        [this] { ++faults_->implausible; }, [this](const char*) { ++faults_->receive; });
  }

 private:
  std::function<void(Msg&&)> cb_;
  Faults* faults_;
};

void apply(dds::DataWriterQos& q, const Qos& t) {
  q.reliability().kind = t.reliable ? dds::RELIABLE_RELIABILITY_QOS : dds::BEST_EFFORT_RELIABILITY_QOS;
  q.durability().kind = t.transient_local ? dds::TRANSIENT_LOCAL_DURABILITY_QOS : dds::VOLATILE_DURABILITY_QOS;
  q.history().kind = dds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = std::max(1, t.depth);
  q.reliability().max_blocking_time = {1, 0};
}
void apply(dds::DataReaderQos& q, const Qos& t) {
  q.reliability().kind = t.reliable ? dds::RELIABLE_RELIABILITY_QOS : dds::BEST_EFFORT_RELIABILITY_QOS;
  q.durability().kind = t.transient_local ? dds::TRANSIENT_LOCAL_DURABILITY_QOS : dds::VOLATILE_DURABILITY_QOS;
  q.history().kind = dds::KEEP_LAST_HISTORY_QOS;
  q.history().depth = std::max(1, t.depth);
}

class FastddsNode final : public Node {
 public:
  explicit FastddsNode(const NodeConfig& c) : config_(c) {
    addresses_ = interface_addresses(c.interfaces);  // throws on a bad interface
    dds::DomainParticipantQos q = dds::PARTICIPANT_QOS_DEFAULT;
    q.name(c.name);
    // THE NETWORK RULE: the configured interfaces only (default loopback), as the FRAME backend.
    use_only(q, addresses_, c.shared_memory);
    participant_ = dds::DomainParticipantFactory::get_instance()->create_participant(c.domain_id, q);
    if (!participant_) throw std::runtime_error("ros2 fastdds: cannot create a participant on domain " + std::to_string(c.domain_id));
    publisher_ = participant_->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
    subscriber_ = participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
    if (!publisher_ || !subscriber_) {
      close();
      throw std::runtime_error("ros2 fastdds: cannot create a publisher/subscriber");
    }
  }
  ~FastddsNode() override { close(); }

  std::string backend() const override { return "fastdds"; }

  void subscribe(const std::string& t, const Qos& q, std::function<void(PointCloud2&&)> cb) override { add_reader<PointCloud2>(t, q, std::move(cb)); }
  void subscribe(const std::string& t, const Qos& q, std::function<void(Odometry&&)> cb) override { add_reader<Odometry>(t, q, std::move(cb)); }
  void subscribe(const std::string& t, const Qos& q, std::function<void(PoseStamped&&)> cb) override { add_reader<PoseStamped>(t, q, std::move(cb)); }
  void subscribe(const std::string& t, const Qos& q, std::function<void(TFMessage&&)> cb) override { add_reader<TFMessage>(t, q, std::move(cb)); }

  void advertise_cloud(const std::string& t, const Qos& q) override { add_writer<PointCloud2>(t, q); }
  void advertise_odometry(const std::string& t, const Qos& q) override { add_writer<Odometry>(t, q); }
  void advertise_pose(const std::string& t, const Qos& q) override { add_writer<PoseStamped>(t, q); }
  void advertise_tf(const std::string& t, const Qos& q) override { add_writer<TFMessage>(t, q); }

  void publish(const std::string& t, const PointCloud2& m) override { write<PointCloud2>(t, m); }
  void publish(const std::string& t, const Odometry& m) override { write<Odometry>(t, m); }
  void publish(const std::string& t, const PoseStamped& m) override { write<PoseStamped>(t, m); }
  void publish(const std::string& t, const TFMessage& m) override { write<TFMessage>(t, m); }

  int matched_readers(const std::string& t) const override {
    std::shared_lock<std::shared_mutex> lock(mutex_);
    auto it = writers_.find(t);
    if (it == writers_.end()) return 0;
    dds::PublicationMatchedStatus s;
    it->second.writer->get_publication_matched_status(s);
    return s.current_count;
  }
  int matched_writers(const std::string& t) const override {
    std::shared_lock<std::shared_mutex> lock(mutex_);
    int n = 0;
    for (const auto& r : readers_)
      if (r.topic == t) {
        dds::SubscriptionMatchedStatus s;
        r.listener->reader->get_subscription_matched_status(s);
        n += s.current_count;
      }
    return n;
  }
  NodeCounters counters() const override { return {faults_.receive.load(), faults_.implausible.load()}; }

 private:
  struct WriterEntry {
    dds::DataWriter* writer = nullptr;
    std::string type;
  };
  struct ReaderEntry {
    std::string topic;
    std::unique_ptr<ReaderBase> listener;
  };

  template <class Msg>
  dds::Topic* topic_of(const std::string& name) {
    using Type = typename Traits<Msg>::Type;
    using Idl = typename Traits<Msg>::Idl;
    // No type information in discovery, as the FRAME backend (fastdds_transport.cpp).
    auto* generated = new Type();
    generated->auto_fill_type_information(false);
    generated->auto_fill_type_object(false);
    dds::TypeSupport type(new CheckedType<Idl, plausible<Idl>>(generated));
    const std::string type_name = type.get_type_name();
    const bool registered = !participant_->find_type(type_name).empty() ||
                            type.register_type(participant_) == ReturnCode_t::RETCODE_OK;
    if (!registered) throw std::runtime_error("ros2 fastdds: cannot register " + type_name);
    auto it = topics_.find(name);
    if (it != topics_.end()) {
      if (it->second->get_type_name() != type_name)
        throw std::logic_error("ros2 fastdds: topic " + name + " is of type " + it->second->get_type_name());
      return it->second;
    }
    dds::Topic* t = participant_->create_topic(name, type_name, dds::TOPIC_QOS_DEFAULT);
    if (!t) throw std::runtime_error("ros2 fastdds: cannot create topic " + name);
    topics_[name] = t;
    return t;
  }

  template <class Msg>
  void add_reader(const std::string& name, const Qos& q, std::function<void(Msg&&)> cb) {
    std::unique_lock<std::shared_mutex> lock(mutex_);
    dds::Topic* t = topic_of<Msg>(name);
    dds::DataReaderQos rq = dds::DATAREADER_QOS_DEFAULT;
    apply(rq, q);
    auto l = std::make_unique<Reader<Msg>>(std::move(cb), &faults_);
    l->reader = subscriber_->create_datareader(t, rq, l.get(), dds::StatusMask::data_available());
    if (!l->reader) throw std::runtime_error("ros2 fastdds: cannot create a reader of " + name);
    readers_.push_back({name, std::move(l)});
  }

  template <class Msg>
  void add_writer(const std::string& name, const Qos& q) {
    std::unique_lock<std::shared_mutex> lock(mutex_);
    if (writers_.count(name)) throw std::logic_error("ros2 fastdds: " + name + " is advertised already");
    dds::Topic* t = topic_of<Msg>(name);
    dds::DataWriterQos wq = dds::DATAWRITER_QOS_DEFAULT;
    apply(wq, q);
    dds::DataWriter* w = publisher_->create_datawriter(t, wq);
    if (!w) throw std::runtime_error("ros2 fastdds: cannot create a writer of " + name);
    writers_[name] = {w, t->get_type_name()};
  }

  template <class Msg>
  void write(const std::string& name, const Msg& m) {
    auto sample = to_idl(m);
    std::shared_lock<std::shared_mutex> lock(mutex_);
    auto it = writers_.find(name);
    if (it == writers_.end() || it->second.type != Traits<Msg>::name)
      throw std::logic_error("ros2 fastdds: " + name + " is not advertised with this type");
    if (!it->second.writer->write(&sample)) throw std::runtime_error("ros2 fastdds: write on " + name + " failed");
  }

  void close() {
    std::unique_lock<std::shared_mutex> lock(mutex_);
    if (!participant_) return;
    for (auto& r : readers_)
      if (r.listener->reader) r.listener->reader->set_listener(nullptr);
    participant_->delete_contained_entities();
    dds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
    participant_ = nullptr;
    readers_.clear();
    writers_.clear();
    topics_.clear();
  }

  NodeConfig config_;
  std::vector<std::string> addresses_;
  mutable std::shared_mutex mutex_;
  dds::DomainParticipant* participant_ = nullptr;
  dds::Publisher* publisher_ = nullptr;
  dds::Subscriber* subscriber_ = nullptr;
  std::map<std::string, dds::Topic*> topics_;
  std::map<std::string, WriterEntry> writers_;
  std::vector<ReaderEntry> readers_;
  Faults faults_;
};

}  // namespace

std::unique_ptr<Node> make_fastdds_node(const NodeConfig& config) { return std::make_unique<FastddsNode>(config); }

std::vector<std::string> fastdds_type_names() {
  return {sm::PointCloud2_PubSubType().getName(), nm::Odometry_PubSubType().getName(),
          gm::PoseStamped_PubSubType().getName(), tm::TFMessage_PubSubType().getName()};
}

}  // namespace frame::transport::ros2
