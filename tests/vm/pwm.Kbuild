# The NXP PCA9685 PWM controller driver, unpatched, as an out-of-tree module (see
# prepare-kernel.sh): a real PWM-class driver the guest can bind on i2c-stub.
obj-m := pwm-pca9685.o
