name: g
clock: replay
nodes:
  - {name: a, stage: counter_source, rate_hz: 10, deadline_ms: 5, on_miss: skip_next, thread: t, params: {count: 3}}
  - {name: b, stage: seq_check}
edges:
  - {from: a.out, to: b.in, capacity: 2, overflow: block, delay: 1}
