# Class table of alight's own BiSeNetV2 (models/alight11_bisenetv2.onnx): the network's output
# channel i is `classes[i]`, mapped onto alight::SemanticClass (the paper's 11 classes).
# `safe` lists the SemanticClass names whose points may become landing sites.
name: alight11
classes:
  - {name: water, class: water}
  - {name: people_animals, class: people_animals}
  - {name: sky, class: sky}
  - {name: trees, class: trees}
  - {name: man_made_obstacles, class: man_made_obstacles}
  - {name: nature_obstacles, class: nature_obstacles}
  - {name: safe_landing_site, class: safe_landing_site}
  - {name: light, class: light}
  - {name: vehicles, class: vehicles}
  - {name: background, class: background}
  - {name: buildings, class: buildings}
safe: [safe_landing_site]
