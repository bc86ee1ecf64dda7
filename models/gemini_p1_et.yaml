# gemini_p1_et.yaml: written by `python -m models.write_models` from the world's channel map
# and models/geometry_matrices.py; do not edit (change the design and regenerate).
model: x1isip1
ifo: X1
sys: ISI
dcuid: 21
rate: 2048
block: 2
foton: foton/X1ISIP1.txt
adc:
- {card: 0, model: PCIe-16AI64SSC, channels: 32, bits: 16}
dac:
- {card: 0, model: PCIe-16AO16, channels: 16, bits: 20}
parts:
  ADC0: {type: adc, card: 0}
  P1_T360_1_X: {type: filter, input: ADC0.0}
  P1_T360_1_Y: {type: filter, input: ADC0.1}
  P1_T360_1_Z: {type: filter, input: ADC0.2}
  P1_T360_2_X: {type: filter, input: ADC0.3}
  P1_T360_2_Y: {type: filter, input: ADC0.4}
  P1_T360_2_Z: {type: filter, input: ADC0.5}
  P1_T360_3_X: {type: filter, input: ADC0.6}
  P1_T360_3_Y: {type: filter, input: ADC0.7}
  P1_T360_3_Z: {type: filter, input: ADC0.8}
  P1_T3602CART:
    type: matrix
    inputs: [P1_T360_1_X, P1_T360_1_Y, P1_T360_1_Z, P1_T360_2_X, P1_T360_2_Y, P1_T360_2_Z, P1_T360_3_X, P1_T360_3_Y,
      P1_T360_3_Z]
    values:
    - [0.333333333333, 0.0, 0.0, 0.333333333333, 0.0, 0.0, 0.333333333333, 0.0, 0.0]
    - [0.0, 0.333333333333, 0.0, 0.0, 0.333333333333, 0.0, 0.0, 0.333333333333, 0.0]
    - [0.0, 0.0, 0.333333333333, 0.0, 0.0, 0.333333333333, 0.0, 0.0, 0.333333333333]
    - [0.0, 0.0, 0.962250448649, 0.0, 0.0, 0.0, 0.0, 0.0, -0.962250448649]
    - [0.0, 0.0, -0.555555555556, 0.0, 0.0, 1.11111111111, 0.0, 0.0, -0.555555555556]
    - [-0.481125224325, 0.277777777778, 0.0, 0.0, -0.555555555556, 0.0, 0.481125224325, 0.277777777778, 0.0]
  P1_COBRI2CART:
    type: matrix
    inputs: [ADC0.9, ADC0.10, ADC0.11, ADC0.12, ADC0.13, ADC0.14]
    values:
    - [-1.07539867831e-13, 0.0, 1.07539867831e-13, 0.0, 0.0, 0.0]
    - [6.2088171641e-14, -1.24176343282e-13, 6.2088171641e-14, 0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.0, 6.2088171641e-14, 6.2088171641e-14, 6.2088171641e-14]
    - [0.0, 0.0, 0.0, 1.43386490442e-13, 0.0, -1.43386490442e-13]
    - [0.0, 0.0, 0.0, -8.27842288547e-14, 1.65568457709e-13, -8.27842288547e-14]
    - [8.27842288547e-14, 8.27842288547e-14, 8.27842288547e-14, 0.0, 0.0, 0.0]
  P1_TILTCAL:
    type: matrix
    inputs: [ADC0.15, ADC0.16]
    values:
    - [1.86264514923e-14, 0.0]
    - [0.0, 1.86264514923e-14]
  P1_TILT2X: {type: filter, input: P1_TILTCAL.2}
  P1_T360_X_TILTCORR:
    type: sum
    inputs: [P1_T3602CART.1, P1_TILT2X]
  P1_BLND_X_T360: {type: filter, input: P1_T360_X_TILTCORR}
  P1_BLND_X_COBRI: {type: filter, input: P1_COBRI2CART.1}
  P1_BLND_X:
    type: sum
    inputs: [P1_BLND_X_T360, P1_BLND_X_COBRI]
  P1_ISO_X: {type: filter, input: P1_BLND_X}
  P1_BLND_Y_T360: {type: filter, input: P1_T3602CART.2}
  P1_BLND_Y_COBRI: {type: filter, input: P1_COBRI2CART.2}
  P1_BLND_Y:
    type: sum
    inputs: [P1_BLND_Y_T360, P1_BLND_Y_COBRI]
  P1_ISO_Y: {type: filter, input: P1_BLND_Y}
  P1_BLND_Z_T360: {type: filter, input: P1_T3602CART.3}
  P1_BLND_Z_COBRI: {type: filter, input: P1_COBRI2CART.3}
  P1_BLND_Z:
    type: sum
    inputs: [P1_BLND_Z_T360, P1_BLND_Z_COBRI]
  P1_ISO_Z: {type: filter, input: P1_BLND_Z}
  P1_BLND_RX_T360: {type: filter, input: P1_T3602CART.4}
  P1_BLND_RX_COBRI: {type: filter, input: P1_COBRI2CART.4}
  P1_BLND_RX:
    type: sum
    inputs: [P1_BLND_RX_T360, P1_BLND_RX_COBRI]
  P1_ISO_RX: {type: filter, input: P1_BLND_RX}
  P1_BLND_RY_T360: {type: filter, input: P1_T3602CART.5}
  P1_BLND_RY_COBRI: {type: filter, input: P1_COBRI2CART.5}
  P1_BLND_RY:
    type: sum
    inputs: [P1_BLND_RY_T360, P1_BLND_RY_COBRI]
  P1_ISO_RY: {type: filter, input: P1_BLND_RY}
  P1_BLND_RZ_T360: {type: filter, input: P1_T3602CART.6}
  P1_BLND_RZ_COBRI: {type: filter, input: P1_COBRI2CART.6}
  P1_BLND_RZ:
    type: sum
    inputs: [P1_BLND_RZ_T360, P1_BLND_RZ_COBRI]
  P1_ISO_RZ: {type: filter, input: P1_BLND_RZ}
  P1_CART2ACT:
    type: matrix
    inputs: [P1_ISO_X, P1_ISO_Y, P1_ISO_Z, P1_ISO_RX, P1_ISO_RY, P1_ISO_RZ]
    values:
    - [0.0, 31700.4139795, 0.0, 0.0, 0.0, 18302.7794339]
    - [-27453.3638167, -15850.2069898, 0.0, 0.0, 0.0, 18302.7794339]
    - [27453.3638167, -15850.2069898, 0.0, 0.0, 0.0, 18302.7794339]
    - [0.0, 0.0, 15850.2069898, 0.0, -36605.5588678, 0.0]
    - [0.0, 0.0, 15850.2069898, 31701.3438992, 18302.7794339, 0.0]
    - [0.0, 0.0, 15850.2069898, -31701.3438992, 18302.7794339, 0.0]
  P1_WD:
    type: dackill
    inputs: [P1_CART2ACT.1, P1_CART2ACT.2, P1_CART2ACT.3, P1_CART2ACT.4, P1_CART2ACT.5, P1_CART2ACT.6]
    limit: 471859.2
  DAC0:
    type: dac
    card: 0
    channels: {0: P1_WD.1, 1: P1_WD.2, 2: P1_WD.3, 3: P1_WD.4, 4: P1_WD.5, 5: P1_WD.6}
daq: {P1_BLND_X: 2048, P1_BLND_X_T360_IN1: 2048, P1_BLND_X_COBRI_IN1: 2048, P1_ISO_X_OUT: 2048, P1_BLND_Y: 2048,
  P1_BLND_Y_T360_IN1: 2048, P1_BLND_Y_COBRI_IN1: 2048, P1_ISO_Y_OUT: 2048, P1_BLND_Z: 2048, P1_BLND_Z_T360_IN1: 2048,
  P1_BLND_Z_COBRI_IN1: 2048, P1_ISO_Z_OUT: 2048, P1_BLND_RX: 2048, P1_BLND_RX_T360_IN1: 2048, P1_BLND_RX_COBRI_IN1: 2048,
  P1_ISO_RX_OUT: 2048, P1_BLND_RY: 2048, P1_BLND_RY_T360_IN1: 2048, P1_BLND_RY_COBRI_IN1: 2048, P1_ISO_RY_OUT: 2048,
  P1_BLND_RZ: 2048, P1_BLND_RZ_T360_IN1: 2048, P1_BLND_RZ_COBRI_IN1: 2048, P1_ISO_RZ_OUT: 2048, P1_TILTCAL_2: 2048,
  P1_TILT2X_OUT: 2048, P1_T360_1_X_OUT: 256, P1_T360_1_Y_OUT: 256, P1_T360_1_Z_OUT: 256, P1_T360_2_X_OUT: 256, P1_T360_2_Y_OUT: 256,
  P1_T360_2_Z_OUT: 256, P1_T360_3_X_OUT: 256, P1_T360_3_Y_OUT: 256, P1_T360_3_Z_OUT: 256, P1_CART2ACT_1: 256, P1_CART2ACT_2: 256,
  P1_CART2ACT_3: 256, P1_CART2ACT_4: 256, P1_CART2ACT_5: 256, P1_CART2ACT_6: 256}
