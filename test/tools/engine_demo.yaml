# The engine on its own: a 200 Hz counter through two busy stages into a checking sink. Its
# stages are the engine's testing stages, which only the test build of the CLI offers:
#   build/tools/alight_test_cli run test/tools/engine_demo.yaml --trace /tmp/t.json
name: engine_demo
clock: realtime
nodes:
  - {name: source, stage: counter_source, params: {count: 400}, rate_hz: 200, core: 0}
  - {name: work, stage: busy, params: {cost_us: 300}, deadline_ms: 2, on_miss: continue, core: 1}
  - {name: more, stage: busy, params: {cost_us: 200}, deadline_ms: 2, thread: work}
  - {name: check, stage: seq_check}
edges:
  - {from: source.out, to: work.in, capacity: 4, overflow: drop_oldest}
  - {from: work.out, to: more.in, capacity: 4}
  - {from: more.out, to: check.in, capacity: 8}
