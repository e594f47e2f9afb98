"""Alert formats road operators and vehicles already read, as pure functions of service events
(no network, no files): ETSI DENM as its-client JSON (:mod:`.denm`) and the DATEX II v3
SituationPublication (:mod:`.datex2`). The mapping of roadwatch's event types onto their codes is
documented in docs/service.md; the facts of the formats are in ../shared/docs/alerts.md."""
