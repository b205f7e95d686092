"""Job stores: the interface (:mod:`service.stores.base`), SQLite and PostgreSQL."""
