#include "transport/transport.hpp"

#include <stdexcept>

#include "transport/inproc/inproc_transport.hpp"
#ifdef FRAME_HAVE_FASTDDS
#include "transport/fastdds/fastdds_transport.hpp"
#endif
#ifdef FRAME_HAVE_CYCLONEDDS
#include "transport/cyclone/cyclone_transport.hpp"
#endif

namespace frame::transport {

std::unique_ptr<Transport> make_transport(const TransportConfig& config) {
  if (config.backend == "inproc") return make_inproc_transport(config);
#ifdef FRAME_HAVE_FASTDDS
  if (config.backend == "fastdds") return make_fastdds_transport(config);
#endif
#ifdef FRAME_HAVE_CYCLONEDDS
  if (config.backend == "cyclonedds") return make_cyclone_transport(config);
#endif
  throw std::invalid_argument("transport backend '" + config.backend +
                              "' is unknown or not built (have: " + available_backends() + ")");
}

std::string available_backends() {
  std::string s = "inproc";
#ifdef FRAME_HAVE_FASTDDS
  s += ", fastdds";
#endif
#ifdef FRAME_HAVE_CYCLONEDDS
  s += ", cyclonedds";
#endif
  return s;
}

}  // namespace frame::transport
