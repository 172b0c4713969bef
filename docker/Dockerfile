# bpf's environment: Debian 13 with FEniCSx 0.9 from Debian's packages (list in packages.txt).
FROM debian:trixie
COPY packages.txt /tmp/packages.txt
RUN apt-get update \
 && sed -e 's/#.*//' -e '/^[[:space:]]*$/d' /tmp/packages.txt \
    | xargs env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/* /tmp/packages.txt
# OpenMPI refuses root unless told; containers often lack CMA, and CI machines have few cores.
ENV OMPI_ALLOW_RUN_AS_ROOT=1 \
    OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 \
    OMPI_MCA_rmaps_base_oversubscribe=1 \
    PRTE_MCA_rmaps_default_mapping_policy=:oversubscribe \
    OMPI_MCA_btl_vader_single_copy_mechanism=none \
    MPLBACKEND=Agg \
    LANG=C.UTF-8
