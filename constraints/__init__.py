"""Mid-level tier: demonstrations, key-frame learning, scenario models, envelopes, aggregation."""

from constraints.envelope import Envelope, EnvelopeFlag

__all__ = ["Envelope", "EnvelopeFlag"]
