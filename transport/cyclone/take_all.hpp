// A Cyclone reader's receive loop, shared by the FRAME backend (cyclone_transport.cpp) and
// the ROS 2 node (transport/ros2/cyclone_node.cpp).
#pragma once

#include <dds/dds.h>

#include <exception>

namespace frame::transport {

// Takes every sample `reader` holds, kBatch a take, and hands each, with its sample info, to
// `each(const void* sample, const dds_sample_info_t&)`; invalid samples (disposals, the
// unregistering of an instance) too, since discovery needs them. Every batch's loan is
// returned, whatever `each` does. It runs on a Cyclone listener thread, and the C library
// cannot unwind an exception: one thrown by `each` is counted by `on_fault(const char* what)`
// (which must not throw), and the loop goes on to the next sample.
template <int kBatch, class Each, class OnFault>
void take_all(dds_entity_t reader, Each&& each, OnFault&& on_fault) noexcept {
  void* samples[kBatch] = {};
  dds_sample_info_t infos[kBatch];
  for (;;) {
    const dds_return_t n = dds_take(reader, samples, infos, kBatch, kBatch);
    if (n <= 0) return;
    for (int i = 0; i < n; ++i) {
      try {
        each(static_cast<const void*>(samples[i]), infos[i]);
      } catch (const std::exception& e) {
        on_fault(e.what());
      } catch (...) {
        on_fault("an exception that is not a std::exception");
      }
    }
    dds_return_loan(reader, samples, n);
    if (n < kBatch) return;
  }
}

}  // namespace frame::transport
