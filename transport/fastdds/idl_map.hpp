// Plain messages <-> the types fastddsgen generates from idl/frame.idl, both directions, for
// every struct of transport/messages.hpp: field by field by name (d.name() <-> m.name), so a
// field that the IDL lacks or spells differently does not compile. Shared by the backend
// and the CDR fuzz target (tests/fuzz/fuzz_cdr.cpp).
#pragma once

#include <type_traits>
#include <utility>
#include <vector>

#include "frame.h"
#include "framePubSubTypes.h"
#include "transport/messages.hpp"

namespace frame::transport::fastdds_map {

namespace idl = frame::idl;

// map_struct(dst, src): one overload a direction a struct, declared first because nested
// sequences (DescriptorBatch.keyframes) map their elements with them.
#define FRAME_DECLARE_IDL_MAP(Msg, Idl, ...)            \
  inline void map_struct(idl::Idl& d, const Msg& m);  \
  inline void map_struct(Msg& m, const idl::Idl& d);
FRAME_WIRE_STRUCTS(FRAME_DECLARE_IDL_MAP)
#undef FRAME_DECLARE_IDL_MAP

// The field types agree (strings, numbers, std::array, sequences of numbers), except a
// sequence of structs, which is mapped element by element.
template <class D, class S>
void map_field(D& d, const S& s) {
  d = s;
}
template <class D, class S>
void map_field(std::vector<D>& d, const std::vector<S>& s) {
  if constexpr (std::is_same_v<D, S>) {
    d = s;
  } else {
    d.clear();
    d.resize(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) map_struct(d[i], s[i]);
  }
}

#define FRAME_TO_IDL_FIELD(type, name, init) map_field(d.name(), m.name);
#define FRAME_FROM_IDL_FIELD(type, name, init) map_field(m.name, d.name());
#define FRAME_DEFINE_IDL_MAP(Msg, Idl, ...)                                                      \
  inline void map_struct(idl::Idl& d, const Msg& m) { FRAME_FIELDS_##Msg(FRAME_TO_IDL_FIELD) }   \
  inline void map_struct(Msg& m, const idl::Idl& d) { FRAME_FIELDS_##Msg(FRAME_FROM_IDL_FIELD) }
FRAME_WIRE_STRUCTS(FRAME_DEFINE_IDL_MAP)
#undef FRAME_DEFINE_IDL_MAP
#undef FRAME_TO_IDL_FIELD
#undef FRAME_FROM_IDL_FIELD

// The generated type of each message (idl::<IDL struct>) and its PubSubType.
template <class Msg>
struct IdlOf;
#define FRAME_DEFINE_IDL_OF(Msg, Idl, ...) \
  template <>                              \
  struct IdlOf<Msg> {                      \
    using type = idl::Idl;                 \
    using pubsub = idl::Idl##PubSubType;   \
  };
FRAME_WIRE_MESSAGES(FRAME_DEFINE_IDL_OF)
#undef FRAME_DEFINE_IDL_OF

template <class Msg>
typename IdlOf<Msg>::type to_idl(const Msg& m) {
  typename IdlOf<Msg>::type d;
  map_struct(d, m);
  return d;
}
template <class Msg, class Idl>
Msg from_idl(const Idl& d) {
  Msg m;
  map_struct(m, d);
  return m;
}

}  // namespace frame::transport::fastdds_map
