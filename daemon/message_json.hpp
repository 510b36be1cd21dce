// The JSON of a wire message, written and read field by field from its list in
// transport/messages.hpp: one key a field, named as in the IDL, in the IDL's order. A pose
// (Pose12) is written in the one transform shape (daemon/transform_json.hpp: 4x4 row-major);
// reading also accepts the flat 12-number [R | t] list that results.json held before, so
// that old state files restore. Used by results.json (Daemon::state_json, load_results) and
// by any command that prints a message.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/common/pose_check.hpp"
#include "core/common/types.hpp"
#include "daemon/transform_json.hpp"
#include "transport/messages.hpp"

namespace frame::daemon {

namespace message_json_detail {

inline Pose pose_of(const transport::Pose12& p) {
  Pose T = Pose::Identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) T.matrix()(r, c) = p[static_cast<std::size_t>(4 * r + c)];
  return T;
}

inline nlohmann::json to_json_field(const transport::Pose12& p) { return transform_json(pose_of(p)); }
inline nlohmann::json to_json_field(const std::string& s) { return s; }
template <class T>
nlohmann::json to_json_field(const T& x);
template <class T>
nlohmann::json to_json_field(const std::vector<T>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& x : v) a.push_back(to_json_field(x));
  return a;
}
template <std::size_t N>
nlohmann::json to_json_field(const std::array<double, N>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (double x : v) a.push_back(x);
  return a;
}

// Each reader: true, or false with *why ("<why>" without the field name; the caller adds it).
inline bool from_json_field(const nlohmann::json& j, std::string* v, std::string* why) {
  if (!j.is_string()) return *why = "is not a string", false;
  *v = j.get<std::string>();
  return true;
}
template <class T>
std::enable_if_t<std::is_integral_v<T>, bool> from_json_field(const nlohmann::json& j, T* v, std::string* why) {
  const bool in_range =
      (j.is_number_unsigned() && j.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<T>::max())) ||
      (j.is_number_integer() && !j.is_number_unsigned() && j.get<int64_t>() >= static_cast<int64_t>(std::numeric_limits<T>::min()) &&
       j.get<int64_t>() <= static_cast<int64_t>(std::numeric_limits<T>::max()));
  if (!in_range) return *why = "is not an integer in range", false;
  *v = j.is_number_unsigned() ? static_cast<T>(j.get<uint64_t>()) : static_cast<T>(j.get<int64_t>());
  return true;
}
template <class T>
std::enable_if_t<std::is_floating_point_v<T>, bool> from_json_field(const nlohmann::json& j, T* v, std::string* why) {
  // nlohmann writes NaN and infinities as null.
  if (j.is_null()) return *why = "is not finite", false;
  if (!j.is_number()) return *why = "is not a number", false;
  const double x = j.get<double>();
  if (!std::isfinite(x) || std::abs(x) > static_cast<double>(std::numeric_limits<T>::max()))
    return *why = "is not finite", false;
  *v = static_cast<T>(x);
  return true;
}
// The transform shape, or the flat 12-number list of older results.json files; either way a
// rigid pose (pose_problem()).
inline bool from_json_field(const nlohmann::json& j, transport::Pose12* v, std::string* why) {
  if (j.is_array() && j.size() == 4) {
    std::string reason;
    const auto T = transform_from_json(j, &reason);
    if (!T) return *why = ": " + reason, false;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) (*v)[static_cast<std::size_t>(4 * r + c)] = T->matrix()(r, c);
    return true;
  }
  if (!j.is_array() || j.size() != 12) return *why = "is not a 4x4 transform (nor 12 numbers)", false;
  for (std::size_t i = 0; i < 12; ++i) {
    if (!j[i].is_number()) return *why = "is not finite", false;
    (*v)[i] = j[i].get<double>();
  }
  if (auto p = pose_problem(pose_of(*v))) return *why = std::string(": ") + describe(*p), false;
  return true;
}
template <class T, std::size_t N>
bool from_json_field(const nlohmann::json& j, std::array<T, N>* v, std::string* why) {
  if (!j.is_array() || j.size() != N) return *why = "is not " + std::to_string(N) + " numbers", false;
  for (std::size_t i = 0; i < N; ++i)
    if (!from_json_field(j[i], &(*v)[i], why)) return false;
  return true;
}
template <class T>
bool from_json_field(const nlohmann::json& j, std::vector<T>* v, std::string* why);

}  // namespace message_json_detail

// Every field of m, by its IDL name.
template <class Msg>
nlohmann::json message_json(const Msg& m) {
  static_assert(transport::is_wire_struct_v<Msg>, "a struct of transport/messages.hpp");
  nlohmann::json j = nlohmann::json::object();
  transport::for_each_field(m, [&j](const char* name, const auto& f) { j[name] = message_json_detail::to_json_field(f); });
  return j;
}

// Reads every field of *m (all required) from j. False with *why = "<field> <reason>" for
// the first field that is missing or not of its type (a pose: not rigid either). Ranges
// beyond the type's (ids, statuses, metrics) are transport::validate()'s to check.
// `aliases` lists older key names a field may have been written under ({field, old key}).
template <class Msg>
bool message_from_json(const nlohmann::json& j, Msg* m, std::string* why,
                       const std::vector<std::pair<std::string, std::string>>& aliases = {}) {
  static_assert(transport::is_wire_struct_v<Msg>, "a struct of transport/messages.hpp");
  if (!j.is_object()) return *why = "not an object", false;
  bool ok = true;
  transport::for_each_field(*m, [&](const char* name, auto& f) {
    if (!ok) return;
    auto it = j.find(name);
    for (const auto& [field, old_key] : aliases)
      if (it == j.end() && field == name) it = j.find(old_key);
    std::string reason;
    if (it == j.end()) reason = " is missing";
    else if (!message_json_detail::from_json_field(*it, &f, &reason)) {
      if (!reason.empty() && reason[0] != ':') reason = " " + reason;
    } else {
      return;
    }
    *why = name + reason;
    ok = false;
  });
  return ok;
}

namespace message_json_detail {
template <class T>
nlohmann::json to_json_field(const T& x) {
  if constexpr (transport::is_wire_struct_v<T>) return message_json(x);
  else return x;
}
template <class T>
bool from_json_field(const nlohmann::json& j, std::vector<T>* v, std::string* why) {
  if (!j.is_array()) return *why = "is not an array", false;
  v->assign(j.size(), T{});
  for (std::size_t i = 0; i < j.size(); ++i) {
    bool ok;
    if constexpr (transport::is_wire_struct_v<T>) ok = message_from_json(j[i], &(*v)[i], why);
    else ok = from_json_field(j[i], &(*v)[i], why);
    if (!ok) return *why = "[" + std::to_string(i) + "] " + *why, false;
  }
  return true;
}
}  // namespace message_json_detail

}  // namespace frame::daemon
