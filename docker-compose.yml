# hil-bench as services: a Zenoh router with mutual TLS and access control, the plant, the ECU
# and the monitor (with the Rerun web viewer), the nodes in Zenoh client mode against the
# router. Before the first `docker compose up` (docs/deployment.md):
#   hil-bench certs --out certs --mounted-at /certs --host zenoh-router --host localhost \
#       --host 127.0.0.1 --listen tls/0.0.0.0:7447 --connect tls/zenoh-router:7447
#   mkdir -p secrets && hil-bench keygen --out secrets/rig.key
# Each service mounts the CA, its own certificate, its own private key and its own Zenoh
# configuration, read-only, and nothing of the others. The brake commands are authenticated
# (security.authenticate, SecOC-style, docs/security.md) with the rig key of secrets/rig.key.
# Without Docker, the same services run as plain processes: see docs/deployment.md.
name: hil-bench

x-node: &node
  build: .
  image: hil-bench:latest
  depends_on: [zenoh-router]
  secrets: [secoc_key]

x-node-env: &node-env
  RERUN_ANALYTICS: "0"
  HIL_BENCH_KEY_FILE: /run/secrets/secoc_key

services:
  zenoh-router:
    image: eclipse/zenoh:1.10.2
    command: ["-c", "/certs/router.json5"]
    volumes:
      - ./certs/ca.pem:/certs/ca.pem:ro
      - ./certs/router.pem:/certs/router.pem:ro
      - ./certs/router-key.pem:/certs/router-key.pem:ro
      - ./certs/router.json5:/certs/router.json5:ro
    ports:
      - "127.0.0.1:7447:7447"
    restart: unless-stopped

  monitor:
    <<: *node
    environment:
      <<: *node-env
      HIL_BENCH_ZENOH_CONFIG: /certs/monitor.json5
    volumes:
      - ./runs:/opt/hil-bench/runs
      - ./certs/ca.pem:/certs/ca.pem:ro
      - ./certs/monitor.pem:/certs/monitor.pem:ro
      - ./certs/monitor-key.pem:/certs/monitor-key.pem:ro
      - ./certs/monitor.json5:/certs/monitor.json5:ro
    command:
      - monitor
      - scenarios/abs_dry_asphalt.yaml
      - --transport
      - zenoh
      - --set
      - transport.zenoh.mode=client
      - --set
      - transport.zenoh.connect=[tls/zenoh-router:7447]
      - --set
      - security.authenticate=true
      - --out
      - runs/compose
      - --rerun
      - serve-web
    ports:
      - "127.0.0.1:9090:9090"
      - "127.0.0.1:9876:9876"

  ecu:
    <<: *node
    cap_add: [SYS_NICE]  # realtime mode: the loop's SCHED_FIFO (transport.priority, docs/architecture.md)
    environment:
      <<: *node-env
      HIL_BENCH_ZENOH_CONFIG: /certs/ecu.json5
    volumes:
      - ./runs:/opt/hil-bench/runs
      - ./certs/ca.pem:/certs/ca.pem:ro
      - ./certs/ecu.pem:/certs/ecu.pem:ro
      - ./certs/ecu-key.pem:/certs/ecu-key.pem:ro
      - ./certs/ecu.json5:/certs/ecu.json5:ro
    command:
      - ecu
      - scenarios/abs_dry_asphalt.yaml
      - --transport
      - zenoh
      - --set
      - transport.zenoh.mode=client
      - --set
      - transport.zenoh.connect=[tls/zenoh-router:7447]
      - --set
      - security.authenticate=true
      - --out
      - runs/compose

  plant:
    <<: *node
    cap_add: [SYS_NICE]  # realtime mode: the loop's SCHED_FIFO (transport.priority, docs/architecture.md)
    depends_on: [zenoh-router, ecu, monitor]
    environment:
      <<: *node-env
      HIL_BENCH_ZENOH_CONFIG: /certs/plant.json5
    volumes:
      - ./runs:/opt/hil-bench/runs
      - ./certs/ca.pem:/certs/ca.pem:ro
      - ./certs/plant.pem:/certs/plant.pem:ro
      - ./certs/plant-key.pem:/certs/plant-key.pem:ro
      - ./certs/plant.json5:/certs/plant.json5:ro
    command:
      - plant
      - scenarios/abs_dry_asphalt.yaml
      - --transport
      - zenoh
      - --set
      - transport.zenoh.mode=client
      - --set
      - transport.zenoh.connect=[tls/zenoh-router:7447]
      - --set
      - security.authenticate=true
      - --out
      - runs/compose
      - --wait-for
      - ecu,monitor

secrets:
  secoc_key:
    file: ./secrets/rig.key
