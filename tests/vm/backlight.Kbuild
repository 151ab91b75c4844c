# The ArcticSand backlight driver, unpatched, as an out-of-tree module (see
# prepare-kernel.sh): a real backlight-class driver the guest can bind on i2c-stub.
obj-m := arcxcnn_bl.o
