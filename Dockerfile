# One image for every hil-bench node (plant, ecu, monitor); the command picks the node.
FROM python:3.11-slim
WORKDIR /opt/hil-bench
COPY pyproject.toml README.md requirements.txt ./
RUN pip install --no-cache-dir --require-hashes -r requirements.txt
COPY hil_bench ./hil_bench
COPY scenarios ./scenarios
RUN pip install --no-cache-dir --no-deps --no-build-isolation . && (rerun analytics disable || true)
ENV RERUN_ANALYTICS=0 PYTHONUNBUFFERED=1
ENTRYPOINT ["hil-bench"]
