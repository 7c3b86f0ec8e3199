"""The film: pixel reconstruction filters (:mod:`jaxrt.film.filters`, sampled or
tabulated) and the splatting film that spreads each sample over the pixels its
filter reaches (:mod:`jaxrt.film.splat`)."""
