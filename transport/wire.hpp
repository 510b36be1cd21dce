// Wire<Msg>: what transport/messages.hpp's FRAME_WIRE_MESSAGES says of a message (topic,
// QoS, handler, publisher field, IDL name, delivery index), as C++ that templates can use,
// and the helpers every backend shares: the iteration over all messages and the size of a
// message held in a delivery queue.
#pragma once

#include <algorithm>
#include <cstddef>
#include <string>
#include <type_traits>
#include <vector>

#include "transport/messages.hpp"
#include "transport/topics.hpp"
#include "transport/transport.hpp"

namespace frame::transport {

// The delivery index of each message: its row in FRAME_WIRE_MESSAGES.
enum class WireIndex : std::size_t {
#define FRAME_INDEX_OF(Msg, ...) Msg,
  FRAME_WIRE_MESSAGES(FRAME_INDEX_OF)
#undef FRAME_INDEX_OF
      count
};
inline constexpr std::size_t kWireMessageCount = static_cast<std::size_t>(WireIndex::count);

template <class Msg>
struct Wire;  // defined for every row of FRAME_WIRE_MESSAGES, and only for those

// The instance key of a keyed topic: the @key fields, joined by a byte no id may hold.
inline void append_key(std::string& k, const std::string& s) { k += s; }
template <class T>
void append_key(std::string& k, const T& x) { k += std::to_string(x); }
template <class... T>
std::string key_of(const T&... fields) {
  std::string k;
  ((append_key(k, fields), k += '\x1f'), ...);
  return k;
}

#define FRAME_DEFINE_WIRE(Msg, Idl, topic_, handler_, publisher_, key_, qos_, subscribed_)      \
  template <>                                                                                  \
  struct Wire<Msg> {                                                                           \
    static constexpr std::size_t index = static_cast<std::size_t>(WireIndex::Msg);             \
    static constexpr const char* topic = topic_;                                               \
    static constexpr const char* idl_name = #Idl; /* registered as "frame::idl::" #Idl */     \
    static constexpr const char* handler_name = #handler_;                                     \
    static constexpr auto handler = &Handlers::handler_;                                       \
    static const std::string& publisher(const Msg& m) { return m.publisher_; }                 \
    static std::string key([[maybe_unused]] const Msg& m) { return key_; }                     \
    static TopicQos qos(const TransportConfig& c) {                                            \
      [[maybe_unused]] const int depth = std::max(1, c.history_depth);                         \
      return qos_;                                                                             \
    }                                                                                          \
    static bool subscribed([[maybe_unused]] const TransportConfig& c) { return subscribed_; }  \
  };
FRAME_WIRE_MESSAGES(FRAME_DEFINE_WIRE)
#undef FRAME_DEFINE_WIRE

template <class T>
struct type_tag {
  using type = T;
};

// f(type_tag<Msg>{}) for every message, in row order.
template <class F>
void for_each_message(F&& f) {
#define FRAME_CALL_FOR(Msg, ...) f(type_tag<Msg>{});
  FRAME_WIRE_MESSAGES(FRAME_CALL_FOR)
#undef FRAME_CALL_FOR
}

// Approximate memory of a message held in a delivery queue: the struct and the heap payload
// of its strings and sequences (nested structs counted the same way).
template <class T>
std::size_t payload_bytes(const T& m);

namespace detail {
template <class T>
std::size_t heap_bytes(const T&) { return 0; }
inline std::size_t heap_bytes(const std::string& s) { return s.size(); }
template <class T>
std::size_t heap_bytes(const std::vector<T>& v) {
  if constexpr (is_wire_struct_v<T>) {
    std::size_t n = 0;
    for (const auto& x : v) n += payload_bytes(x);
    return n;
  } else {
    return sizeof(T) * v.size();
  }
}
}  // namespace detail

template <class T>
std::size_t payload_bytes(const T& m) {
  static_assert(is_wire_struct_v<T>, "payload_bytes of a struct of transport/messages.hpp");
  std::size_t n = sizeof m;
  for_each_field(m, [&n](const char*, const auto& f) { n += detail::heap_bytes(f); });
  return n;
}

}  // namespace frame::transport
