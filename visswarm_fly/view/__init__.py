"""Seeing a run: the self-contained 3-D replay page (`visswarm-fly view`) and animations
for papers and slides (`visswarm-fly animate`).

- `replay`: a run directory resampled on a regular time grid (positions, 3 m violations,
  thinned metrics); `timeline`: roles, states and fired steps from summary.json (pure);
- `payload` + `page`: the page's data block and the one HTML file (three.js inline);
- `animation`: top and side view with a metrics strip, as GIF (Pillow) or MP4 (the
  `video` extra's bundled ffmpeg).
"""
