#!/bin/bash
# The same sweep locally and through a 2-node Ray cluster on this machine (loopback addresses only); run from a
# checkout with its venv active. Results land in /tmp/acc43/{local,cluster}; the cluster is stopped at the end.
set -u
mkdir -p /tmp/acc43
export OMP_NUM_THREADS=1 RAY_USAGE_STATS_ENABLED=0 RAY_DISABLE_DOCKER_CPU_WARNING=1
ARGS="--families Reach2D-v0 --methods peril noisy_bc --seeds 0 1 --budget cpu"
RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 python benchmarks/reproduce.py $ARGS --out-dir /tmp/acc43/local --max-concurrent 2 > /tmp/acc43/local.log 2>&1
echo "local rc $?"
export RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=1 RAY_AUTH_TOKEN=$(python -c "import secrets; print(secrets.token_hex(32))")
PORT=36379
NODE="--num-cpus 1 --object-store-memory 100000000 --disable-usage-stats"
ray start --node-ip-address 127.0.0.2 --head --port $PORT $NODE --include-dashboard=false --temp-dir /tmp/acc43/rh > /tmp/acc43/head.log 2>&1
ray start --node-ip-address 127.0.0.3 --address 127.0.0.2:$PORT $NODE --temp-dir /tmp/acc43/rw > /tmp/acc43/worker.log 2>&1
python benchmarks/reproduce.py $ARGS --out-dir /tmp/acc43/cluster --address 127.0.0.2:$PORT --storage /tmp/acc43/storage > /tmp/acc43/cluster.log 2>&1
echo "cluster rc $?"
ray stop > /dev/null
