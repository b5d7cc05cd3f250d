# crush_storage: the job server's SQLite store, the only code in the project that includes sqlite3.
# It knows nothing of gRPC or protobuf: plain structs in, plain structs out (docs in store.h).
find_package(SQLite3 REQUIRED)

add_library(crush_storage write_queue.cpp row_codec.cpp store_queries.cpp store_studies.cpp
                          store_leases.cpp store_events.cpp store_results.cpp sqlite_db.cpp
                          schema.cpp reader_views.cpp database_lock.cpp)
target_include_directories(crush_storage PUBLIC ${PROJECT_SOURCE_DIR}/server)
target_link_libraries(crush_storage PUBLIC crush::common PRIVATE SQLite::SQLite3 Threads::Threads)
crush_target_warnings(crush_storage)
