# gemini_p1_lgwa.yaml: written by `python -m models.write_models` from the world's channel map
# and models/geometry_matrices.py; do not edit (change the design and regenerate).
model: x1isip1lgwa
ifo: X1
sys: ISI
dcuid: 23
rate: 2048
block: 2
foton: foton/X1ISIP1LGWA.txt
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
  P1_BLND_X_T360: {type: filter, input: P1_T3602CART.1}
  P1_BLND_X_COBRI: {type: filter, input: P1_COBRI2CART.1}
  P1_BLND_X:
    type: sum
    inputs: [P1_BLND_X_T360, P1_BLND_X_COBRI]
  P1_ISO_X: {type: filter, input: P1_BLND_X}
  P1_CART2ACT:
    type: matrix
    inputs: [P1_ISO_X]
    values:
    - [0.0]
    - [-27453.3638167]
    - [27453.3638167]
    - [0.0]
    - [0.0]
    - [0.0]
  P1_WD:
    type: dackill
    inputs: [P1_CART2ACT.1, P1_CART2ACT.2, P1_CART2ACT.3, P1_CART2ACT.4, P1_CART2ACT.5, P1_CART2ACT.6]
    limit: 471859.2
  DAC0:
    type: dac
    card: 0
    channels: {0: P1_WD.1, 1: P1_WD.2, 2: P1_WD.3, 3: P1_WD.4, 4: P1_WD.5, 5: P1_WD.6}
daq: {P1_BLND_X: 2048, P1_BLND_X_T360_IN1: 2048, P1_BLND_X_COBRI_IN1: 2048, P1_ISO_X_OUT: 2048, P1_T360_1_X_OUT: 256,
  P1_T360_1_Y_OUT: 256, P1_T360_1_Z_OUT: 256, P1_T360_2_X_OUT: 256, P1_T360_2_Y_OUT: 256, P1_T360_2_Z_OUT: 256,
  P1_T360_3_X_OUT: 256, P1_T360_3_Y_OUT: 256, P1_T360_3_Z_OUT: 256, P1_CART2ACT_1: 256, P1_CART2ACT_2: 256, P1_CART2ACT_3: 256,
  P1_CART2ACT_4: 256, P1_CART2ACT_5: 256, P1_CART2ACT_6: 256, ADC0_17: 2048, ADC0_18: 2048, ADC0_19: 2048}
