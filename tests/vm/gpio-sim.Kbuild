# gpio-sim with the interrupt simulator it needs, as one out-of-tree module (see
# prepare-kernel.sh): Debian builds neither.
obj-m := gpio-sim.o
gpio-sim-y := gpio-sim-core.o irq_sim.o
