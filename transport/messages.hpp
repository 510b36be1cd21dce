// The one description of every wire message besides idl/frame.idl: its fields (C++ type,
// name as in the IDL, default), in the IDL's order, and a row of FRAME_WIRE_MESSAGES (topic,
// QoS, handler, the field naming its publisher). From these lists come the plain structs
// below, the Handlers and Transport::publish overloads (transport.hpp), the Wire<Msg> traits
// (wire.hpp), both backends' mappings onto their generated types, the delivery to handlers
// (dispatcher.hpp), the queue's size estimate, the tests' comparisons and the JSON of a
// message (daemon/message_json.hpp). Adding a message: transport/README.md "Adding a message".
//
// Why an X-macro rather than a traits table of member pointers: a field has to be reached by
// its name in three type systems that share nothing but that name (these structs, the
// accessors d.name() that fastddsgen generates, the C members d.name that idlc generates);
// only the preprocessor can stamp one name into all three, and a field missing from a
// backend's type is then a compile error, not a silently unmapped field. What needs no
// generated type (sizes, equality, JSON) walks the same list through for_each_field().
//
// F(type, name, default): the type must be one token list without a top-level comma (hence
// the aliases below). Field comments are the documentation of the wire format.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <type_traits>
#include <vector>

namespace frame::transport {

using Pose12 = std::array<double, 12>;  // 3x4 row-major [R | t]
using Point3d = std::array<double, 3>;
using Point3f = std::array<float, 3>;
using Quat4f = std::array<float, 4>;    // unit quaternion x y z w
using FloatSeq = std::vector<float>;
using Int16Seq = std::vector<int16_t>;
using ByteSeq = std::vector<uint8_t>;

// A keyframe inside a DescriptorBatch (not a message of its own): 108 B in CDR with the
// fourier backend's 64-dimension q. Only what retrieval and the first guess need: w (the yaw
// descriptor, 4x q's size) travels with a sphere, for the candidate pairs alone
// (SubmapChunk.w_*). Encoding and decoding: transport/descriptor_wire.hpp.
#define FRAME_FIELDS_KeyframeDescriptorMsg(F)                                                  \
  F(int32_t, keyframe, 0)                                                                      \
  F(Point3f, position, {})  /* T_map_sensor's translation, metres from the batch's origin */   \
  F(Quat4f, rotation, {})   /* T_map_sensor's rotation, unit quaternion x y z w */             \
  F(float, q_offset, 0.0f)  /* q[i] = q_offset + q_step * q_codes[i] */                         \
  F(float, q_step, 0.0f)                                                                       \
  F(ByteSeq, q_codes, {})   /* the retrieval descriptor, a byte a dimension (backend's size) */

#define FRAME_FIELDS_DescriptorBatch(F)                                                       \
  F(std::string, robot_id, {})                                                              \
  F(uint32_t, batch, 0)          /* consecutive batches of one robot */                     \
  F(std::string, backend, {})    /* descriptor backend name: peers must use the same one */ \
  F(Point3d, origin, {})         /* metres, own map frame: keyframe positions are from it */ \
  F(std::vector<KeyframeDescriptorMsg>, keyframes, {})

#define FRAME_FIELDS_Status(F)                                                                 \
  F(std::string, robot_id, {})                                                               \
  F(std::string, version, {})    /* software version (incompatible majors are refused) */    \
  F(std::string, descriptor_backend, {})                                                     \
  F(uint32_t, keyframes, 0)                                                                  \
  F(uint64_t, map_points, 0)                                                                 \
  F(uint64_t, instance, 0)       /* random at start: two processes with one id collide */    \
  F(double, stamp, 0.0)          /* seconds since the epoch */

#define FRAME_FIELDS_SubmapRequest(F)                                                   \
  F(std::string, requester, {})                                                       \
  F(std::string, responder, {})                                                       \
  F(uint32_t, request_id, 0)                                                          \
  F(int32_t, keyframe, 0)        /* the responder's keyframe at the sphere's centre */ \
  F(float, radius, 10.0f)        /* metres */

// Points are int16 offsets from `center` times `scale` (metres); crc32 covers this chunk's xyz.
// Chunk 0 also carries the responder's w of the requested keyframe (w[i] = w_offset + w_step
// * w_codes[i]): the merge needs it only for the pairs whose spheres it fetches.
#define FRAME_FIELDS_SubmapChunk(F)                          \
  F(std::string, requester, {})                            \
  F(std::string, responder, {})                            \
  F(uint32_t, request_id, 0)                               \
  F(uint32_t, chunk, 0)                                    \
  F(uint32_t, chunk_count, 0)                              \
  F(uint32_t, total_points, 0)                             \
  F(Point3d, center, {})         /* metres, map frame */   \
  F(float, scale, 0.001f)        /* metres a step */       \
  F(Int16Seq, xyz, {})           /* 3 a point */           \
  F(uint32_t, crc32, 0)                                    \
  F(float, w_offset, 0.0f)                                 \
  F(float, w_step, 0.0f)                                   \
  F(ByteSeq, w_codes, {})        /* chunk 0 only, else empty */

#define FRAME_FIELDS_MergeResultMsg(F)                                                    \
  F(std::string, robot_id, {})   /* the own robot (target frame) */                     \
  F(std::string, peer_id, {})    /* the peer robot (source frame) */                    \
  F(std::string, status, {})     /* "merged", "no_overlap", "composed" */               \
  F(Pose12, T_own_peer, {})      /* maps peer-map points into the own map */            \
  F(int32_t, own_keyframe, -1)                                                          \
  F(int32_t, peer_keyframe, -1)                                                         \
  F(double, fitness, 0.0)                                                               \
  F(double, rmse_m, 0.0)                                                                \
  F(double, inlier_ratio, 0.0)                                                          \
  F(double, min_eigenvalue, 0.0)                                                        \
  F(double, stamp, 0.0)          /* seconds since the epoch */                          \
  F(std::string, via, {})        /* for composed results: the robots it went through */

// A SLAM process (or bridge) feeding the daemon.
#define FRAME_FIELDS_KeyframeMsg(F)                                 \
  F(std::string, robot_id, {})                                    \
  F(int32_t, keyframe, 0)                                         \
  F(Pose12, pose, {})            /* T_map_sensor */               \
  F(double, stamp, 0.0)                                           \
  F(FloatSeq, xyz, {})           /* sensor-frame points, 3 floats each */

// The messages, one row each:
//   M(C++ type, IDL struct of idl/frame.idl, topic, handler in Handlers, field naming the
//     publisher (security.hpp), the IDL's @key fields as key_of(m.a, m.b) (an instance of a
//     keyed history), QoS (topics.hpp; `depth` = config history_depth, at least 1),
//     subscribed (an expression of the TransportConfig `c`))
// The row order is the delivery index (Wire<Msg>::index); it is not on the wire.
#define FRAME_WIRE_MESSAGES(M)                                                                          \
  M(DescriptorBatch, DescriptorBatch, kTopicDescriptors, on_descriptors, robot_id,                      \
    key_of(m.robot_id, m.batch), descriptor_qos(depth), true)                                           \
  M(Status, RobotStatus, kTopicStatus, on_status, robot_id, key_of(m.robot_id), status_qos(), true)     \
  M(SubmapRequest, SubmapRequest, kTopicSubmapRequest, on_submap_request, requester, key_of(),          \
    request_qos(), true)                                                                                \
  M(SubmapChunk, SubmapChunk, kTopicSubmapReply, on_submap_chunk, responder, key_of(), reply_qos(), true) \
  M(MergeResultMsg, MergeResult, kTopicMergeResult, on_merge_result, robot_id,                          \
    key_of(m.robot_id, m.peer_id), merge_qos(), true)                                                   \
  M(KeyframeMsg, KeyframeInput, kTopicKeyframes, on_keyframe, robot_id, key_of(), keyframe_qos(depth),  \
    c.subscribe_keyframes)

// Every struct with a field list: the nested ones first (a mapping uses them), then the
// messages. S(C++ type, IDL struct, ...): a nested struct's third argument is `nested`.
#define FRAME_WIRE_STRUCTS(S) \
  S(KeyframeDescriptorMsg, KeyframeDescriptor, nested) FRAME_WIRE_MESSAGES(S)

// ---- the structs ----------------------------------------------------------------------------

#define FRAME_DECLARE_FIELD(type, name, init) type name = init;
#define FRAME_DECLARE_STRUCT(Msg, ...) \
  struct Msg {                         \
    FRAME_FIELDS_##Msg(FRAME_DECLARE_FIELD) \
  };
FRAME_WIRE_STRUCTS(FRAME_DECLARE_STRUCT)
#undef FRAME_DECLARE_STRUCT
#undef FRAME_DECLARE_FIELD

// ---- the field visitor ---------------------------------------------------------------------
// for_each_field(m, v) calls v(name, field) for every field in the IDL's order (m const or not).

#define FRAME_VISIT_FIELD(type, name, init) v(#name, m.name);
#define FRAME_DEFINE_VISIT(Msg, ...)                                                       \
  template <class V>                                                                       \
  void for_each_field(const Msg& m, V&& v) { FRAME_FIELDS_##Msg(FRAME_VISIT_FIELD) }       \
  template <class V>                                                                       \
  void for_each_field(Msg& m, V&& v) { FRAME_FIELDS_##Msg(FRAME_VISIT_FIELD) }
FRAME_WIRE_STRUCTS(FRAME_DEFINE_VISIT)
#undef FRAME_DEFINE_VISIT
#undef FRAME_VISIT_FIELD

// Is T a struct of the lists above (KeyframeDescriptorMsg or a message)?
template <class T>
struct is_wire_struct : std::false_type {};
#define FRAME_MARK_WIRE_STRUCT(Msg, ...) \
  template <>                            \
  struct is_wire_struct<Msg> : std::true_type {};
FRAME_WIRE_STRUCTS(FRAME_MARK_WIRE_STRUCT)
#undef FRAME_MARK_WIRE_STRUCT
template <class T>
inline constexpr bool is_wire_struct_v = is_wire_struct<T>::value;

// ---- field-wise comparison ----------------------------------------------------------------
// "" when a and b are equal field by field (floats compared exactly: what was sent must
// arrive bit for bit), else the path of the first field that differs, e.g. "keyframes[2].q".

#define FRAME_DECLARE_DIFFERENCE(Msg, ...) inline std::string first_difference(const Msg& a, const Msg& b);
FRAME_WIRE_STRUCTS(FRAME_DECLARE_DIFFERENCE)
#undef FRAME_DECLARE_DIFFERENCE

template <class T>
std::string field_difference(const T& a, const T& b) {
  if constexpr (is_wire_struct_v<T>) {
    return first_difference(a, b);
  } else {
    return a == b ? std::string() : std::string("=");
  }
}
template <class T>
std::string field_difference(const std::vector<T>& a, const std::vector<T>& b) {
  if (a.size() != b.size()) return ".size";
  if constexpr (is_wire_struct_v<T>) {
    for (std::size_t i = 0; i < a.size(); ++i) {
      const std::string d = first_difference(a[i], b[i]);
      if (!d.empty()) return "[" + std::to_string(i) + "]." + d;
    }
    return {};
  } else {
    return a == b ? std::string() : std::string("=");
  }
}

#define FRAME_COMPARE_FIELD(type, name, init)                        \
  {                                                                  \
    const std::string d = field_difference(a.name, b.name);          \
    if (!d.empty()) return d == "=" ? std::string(#name) : #name + d; \
  }
#define FRAME_DEFINE_DIFFERENCE(Msg, ...)                               \
  inline std::string first_difference(const Msg& a, const Msg& b) {   \
    FRAME_FIELDS_##Msg(FRAME_COMPARE_FIELD) return {};                  \
  }
FRAME_WIRE_STRUCTS(FRAME_DEFINE_DIFFERENCE)
#undef FRAME_DEFINE_DIFFERENCE
#undef FRAME_COMPARE_FIELD

}  // namespace frame::transport
