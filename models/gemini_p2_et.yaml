# gemini_p2_et.yaml: written by `python -m models.write_models` from the world's channel map
# and models/geometry_matrices.py; do not edit (change the design and regenerate).
model: x1isip2
ifo: X1
sys: ISI
dcuid: 22
rate: 2048
block: 2
foton: foton/X1ISIP2.txt
adc:
- {card: 0, model: PCIe-16AI64SSC, channels: 32, bits: 16}
dac:
- {card: 0, model: PCIe-16AO16, channels: 16, bits: 20}
parts:
  ADC0: {type: adc, card: 0}
  P2_T360_1_X: {type: filter, input: ADC0.0}
  P2_T360_1_Y: {type: filter, input: ADC0.1}
  P2_T360_1_Z: {type: filter, input: ADC0.2}
  P2_T360_2_X: {type: filter, input: ADC0.3}
  P2_T360_2_Y: {type: filter, input: ADC0.4}
  P2_T360_2_Z: {type: filter, input: ADC0.5}
  P2_T360_3_X: {type: filter, input: ADC0.6}
  P2_T360_3_Y: {type: filter, input: ADC0.7}
  P2_T360_3_Z: {type: filter, input: ADC0.8}
  P2_T3602CART:
    type: matrix
    inputs: [P2_T360_1_X, P2_T360_1_Y, P2_T360_1_Z, P2_T360_2_X, P2_T360_2_Y, P2_T360_2_Z, P2_T360_3_X, P2_T360_3_Y,
      P2_T360_3_Z]
    values:
    - [0.333333333333, 0.0, 0.0, 0.333333333333, 0.0, 0.0, 0.333333333333, 0.0, 0.0]
    - [0.0, 0.333333333333, 0.0, 0.0, 0.333333333333, 0.0, 0.0, 0.333333333333, 0.0]
    - [0.0, 0.0, 0.333333333333, 0.0, 0.0, 0.333333333333, 0.0, 0.0, 0.333333333333]
    - [0.0, 0.0, 0.962250448649, 0.0, 0.0, 0.0, 0.0, 0.0, -0.962250448649]
    - [0.0, 0.0, -0.555555555556, 0.0, 0.0, 1.11111111111, 0.0, 0.0, -0.555555555556]
    - [-0.481125224325, 0.277777777778, 0.0, 0.0, -0.555555555556, 0.0, 0.481125224325, 0.277777777778, 0.0]
  P2_COBRI2CART:
    type: matrix
    inputs: [ADC0.9, ADC0.10, ADC0.11, ADC0.12, ADC0.13, ADC0.14]
    values:
    - [-1.07539867831e-13, 0.0, 1.07539867831e-13, 0.0, 0.0, 0.0]
    - [6.2088171641e-14, -1.24176343282e-13, 6.2088171641e-14, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 6.2088171641e-14, 6.2088171641e-14, 6.2088171641e-14]
    - [0.0, 0.0, 0.0, 1.43386490442e-13, 0.0, -1.43386490442e-13]
    - [0.0, 0.0, 0.0, -8.27842288547e-14, 1.65568457709e-13, -8.27842288547e-14]
    - [8.27842288547e-14, 8.27842288547e-14, 8.27842288547e-14, 0.0, 0.0, 0.0]
  P2_BLND_X_T360: {type: filter, input: P2_T3602CART.1}
  P2_BLND_X_COBRI: {type: filter, input: P2_COBRI2CART.1}
  P2_BLND_X:
    type: sum
    inputs: [P2_BLND_X_T360, P2_BLND_X_COBRI]
  P2_ISO_X: {type: filter, input: P2_BLND_X}
  P2_BLND_Y_T360: {type: filter, input: P2_T3602CART.2}
  P2_BLND_Y_COBRI: {type: filter, input: P2_COBRI2CART.2}
  P2_BLND_Y:
    type: sum
    inputs: [P2_BLND_Y_T360, P2_BLND_Y_COBRI]
  P2_ISO_Y: {type: filter, input: P2_BLND_Y}
  P2_BLND_Z_T360: {type: filter, input: P2_T3602CART.3}
  P2_BLND_Z_COBRI: {type: filter, input: P2_COBRI2CART.3}
  P2_BLND_Z:
    type: sum
    inputs: [P2_BLND_Z_T360, P2_BLND_Z_COBRI]
  P2_ISO_Z: {type: filter, input: P2_BLND_Z}
  P2_BLND_RX_T360: {type: filter, input: P2_T3602CART.4}
  P2_BLND_RX_COBRI: {type: filter, input: P2_COBRI2CART.4}
  P2_BLND_RX:
    type: sum
    inputs: [P2_BLND_RX_T360, P2_BLND_RX_COBRI]
  P2_ISO_RX: {type: filter, input: P2_BLND_RX}
  P2_BLND_RY_T360: {type: filter, input: P2_T3602CART.5}
  P2_BLND_RY_COBRI: {type: filter, input: P2_COBRI2CART.5}
  P2_BLND_RY:
    type: sum
    inputs: [P2_BLND_RY_T360, P2_BLND_RY_COBRI]
  P2_ISO_RY: {type: filter, input: P2_BLND_RY}
  P2_BLND_RZ_T360: {type: filter, input: P2_T3602CART.6}
  P2_BLND_RZ_COBRI: {type: filter, input: P2_COBRI2CART.6}
  P2_BLND_RZ:
    type: sum
    inputs: [P2_BLND_RZ_T360, P2_BLND_RZ_COBRI]
  P2_ISO_RZ: {type: filter, input: P2_BLND_RZ}
  P2_SPICAL:
    type: matrix
    inputs: [ADC0.17, ADC0.18, ADC0.19, ADC0.20, ADC0.21, ADC0.22]
    values:
    - [-1.86264514923e-14, 0.0, 0.0, 0.0, 0.0, 0.0]
    - [0.0, -1.86264514923e-14, 0.0, 0.0, 0.0, 0.0]
    - [0.0, 0.0, -1.86264514923e-14, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, -1.86264514923e-14, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 0.0, -1.86264514923e-14, 0.0]
    - [0.0, 0.0, 0.0, 0.0, 0.0, -1.86264514923e-14]
  P2_SPI_X: {type: filter, input: P2_SPICAL.1}
  P2_DRV_X:
    type: sum
    inputs: [P2_ISO_X, P2_SPI_X]
  P2_SPI_Y: {type: filter, input: P2_SPICAL.2}
  P2_DRV_Y:
    type: sum
    inputs: [P2_ISO_Y, P2_SPI_Y]
  P2_SPI_RX: {type: filter, input: P2_SPICAL.4}
  P2_DRV_RX:
    type: sum
    inputs: [P2_ISO_RX, P2_SPI_RX]
  P2_SPI_RY: {type: filter, input: P2_SPICAL.5}
  P2_DRV_RY:
    type: sum
    inputs: [P2_ISO_RY, P2_SPI_RY]
  P2_CART2ACT:
    type: matrix
    inputs: [P2_DRV_X, P2_DRV_Y, P2_ISO_Z, P2_DRV_RX, P2_DRV_RY, P2_ISO_RZ]
    values:
    - [0.0, 31700.4139795, 0.0, 0.0, 0.0, 18302.7794339]
    - [-27453.3638167, -15850.2069898, 0.0, 0.0, 0.0, 18302.7794339]
    - [27453.3638167, -15850.2069898, 0.0, 0.0, 0.0, 18302.7794339]
    - [0.0, 0.0, 15850.2069898, 0.0, -36605.5588678, 0.0]
    - [0.0, 0.0, 15850.2069898, 31701.3438992, 18302.7794339, 0.0]
    - [0.0, 0.0, 15850.2069898, -31701.3438992, 18302.7794339, 0.0]
  P2_WD:
    type: dackill
    inputs: [P2_CART2ACT.1, P2_CART2ACT.2, P2_CART2ACT.3, P2_CART2ACT.4, P2_CART2ACT.5, P2_CART2ACT.6]
    limit: 471859.2
  DAC0:
    type: dac
    card: 0
    channels: {0: P2_WD.1, 1: P2_WD.2, 2: P2_WD.3, 3: P2_WD.4, 4: P2_WD.5, 5: P2_WD.6}
daq: {P2_BLND_X: 2048, P2_BLND_X_T360_IN1: 2048, P2_BLND_X_COBRI_IN1: 2048, P2_ISO_X_OUT: 2048, P2_BLND_Y: 2048,
  P2_BLND_Y_T360_IN1: 2048, P2_BLND_Y_COBRI_IN1: 2048, P2_ISO_Y_OUT: 2048, P2_BLND_Z: 2048, P2_BLND_Z_T360_IN1: 2048,
  P2_BLND_Z_COBRI_IN1: 2048, P2_ISO_Z_OUT: 2048, P2_BLND_RX: 2048, P2_BLND_RX_T360_IN1: 2048, P2_BLND_RX_COBRI_IN1: 2048,
  P2_ISO_RX_OUT: 2048, P2_BLND_RY: 2048, P2_BLND_RY_T360_IN1: 2048, P2_BLND_RY_COBRI_IN1: 2048, P2_ISO_RY_OUT: 2048,
  P2_BLND_RZ: 2048, P2_BLND_RZ_T360_IN1: 2048, P2_BLND_RZ_COBRI_IN1: 2048, P2_ISO_RZ_OUT: 2048, P2_SPICAL_1: 2048,
  P2_SPICAL_2: 2048, P2_SPICAL_3: 2048, P2_SPICAL_4: 2048, P2_SPICAL_5: 2048, P2_SPICAL_6: 2048, P2_SPI_X_OUT: 2048,
  P2_SPI_Y_OUT: 2048, P2_SPI_RX_OUT: 2048, P2_SPI_RY_OUT: 2048, P2_T360_1_X_OUT: 256, P2_T360_1_Y_OUT: 256, P2_T360_1_Z_OUT: 256,
  P2_T360_2_X_OUT: 256, P2_T360_2_Y_OUT: 256, P2_T360_2_Z_OUT: 256, P2_T360_3_X_OUT: 256, P2_T360_3_Y_OUT: 256,
  P2_T360_3_Z_OUT: 256, P2_CART2ACT_1: 256, P2_CART2ACT_2: 256, P2_CART2ACT_3: 256, P2_CART2ACT_4: 256, P2_CART2ACT_5: 256,
  P2_CART2ACT_6: 256}
