"""XLA plumbing, apart from the rendering code: fusion barriers
(:mod:`jaxrt.xla.fusion`), stream compaction (:mod:`jaxrt.xla.compaction`), one host
device per CPU core (:mod:`jaxrt.xla.host_devices`) and the persistent compilation
cache (:mod:`jaxrt.xla.compile_cache`)."""
