# isph_petsc on Debian 12: the same install script as the README's quick start, so the image
# cannot drift from what users run.   docker build -f docker/Dockerfile -t isph_petsc .
FROM debian:bookworm
RUN apt-get update -qq && apt-get install -y -qq --no-install-recommends python3 python3-pip \
        ca-certificates && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/isph_petsc
COPY . .
RUN rm -rf .venv && bash scripts/install.sh && rm -rf /var/lib/apt/lists/*
ENV PATH=/opt/isph_petsc/.venv/bin:$PATH \
    OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
# Default: the still-water case; override, e.g. docker run isph_petsc isph-petsc cases
CMD ["isph-petsc", "run", "still_water", "--output", "results/still_water.h5"]
