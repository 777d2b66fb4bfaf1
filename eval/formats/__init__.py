"""The files vvplan reads and writes, with their validation.

    plans      scenario and plan interchange formats (DESIGN.md "Interchange formats"),
               deterministic JSON, the atomic writer
    truth      <log>.truth.json: the true obstacles and trajectory of a synthetic log
    manifest   run folders' manifest.json and the one provenance record (git, packages, machine)
    recording  rerun recordings (.rrd): entity paths, timelines, blueprint
"""
