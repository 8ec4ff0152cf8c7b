"""Layer 3, steering (MODEL.md sections 7-8): open-loop gaits (``gaits``), the extremum-seeking
controller and noisy sensor (``controller``), the steering-law interface (``law``) and the
built-in laws (``laws``), signal fields J(x, y) (``fields``) and the ES gait that joins a law to
the sensor (``seeking``).

May import: ``base`` and, of the model, only the pose and gait interface (``model.inputs``) and
the sensor's place on the foil (``model.shape.nose_x``): steering sees the pose and the signal.
"""
