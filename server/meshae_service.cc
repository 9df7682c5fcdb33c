#include "server/meshae_service.h"

#include <utility>

namespace meshae::server {

MeshaeServiceImpl::MeshaeServiceImpl(LatentService* latent, TrainingJobs* jobs, ModelStore* store,
                                     WorkerPool* pool, MeshaeServiceOptions options, WorkerPool* training_pool)
    : latent_(latent),
      jobs_(jobs),
      store_(store),
      options_([&] {
        options.convert.ingest = latent->options().ingest;  // one policy: the LatentService's
        return std::move(options);
      }()),
      auth_(options_.token),
      setup_{&auth_, pool, options_.observer},
      training_setup_{&auth_, training_pool != nullptr ? training_pool : pool, options_.observer},
      watcher_slots_(options_.max_watchers) {}

}  // namespace meshae::server
