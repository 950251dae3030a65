{down: {interlaced: true, field: top}, control: {mode_input_channel: -1}, dac: {kind: csv}}
