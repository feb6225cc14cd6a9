// File: dds_take.h
// -----------------------------------------------------------------------------
// Taking every sample a DDS reader holds, in batches, with the loan returned:
// the one loop the node's and the server's links (node_link.cc, server_link.cc)
// read their topics with. Internal to kinmocap_net.
#pragma once

#include <cstddef>
#include <dds/dds.h>

namespace kinmocap::internal {

// Takes up to 32 samples at a time from `reader` and hands each (with its info) to `use(void* sample, const
// dds_sample_info_t& info)`, until none is left. Invalid samples (instance state changes) are handed too.
template <typename Use>
void TakeAll(dds_entity_t reader, Use use) {
  constexpr std::size_t kBatch = 32;
  for (;;) {
    void* samples[kBatch] = {};
    dds_sample_info_t info[kBatch];
    const dds_return_t n = dds_take(reader, samples, info, kBatch, kBatch);
    if (n <= 0) return;
    for (dds_return_t i = 0; i < n; ++i) use(samples[i], info[i]);
    dds_return_loan(reader, samples, n);
    if (static_cast<std::size_t>(n) < kBatch) return;
  }
}

}  // namespace kinmocap::internal
