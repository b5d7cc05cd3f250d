// A fresh SQLite store file in its own temporary directory, removed after the test: the base of
// the store's test fixtures (storage_test.cpp, reader_views_test.cpp).
#pragma once

#include <filesystem>
#include <memory>
#include <stdlib.h>
#include <string>
#include <system_error>

#include <gtest/gtest.h>

#include "storage/store.h"

namespace crush::storage {

class StoreFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string templ =
        (std::filesystem::temp_directory_path() / "crush-store-test-XXXXXX").string();
    ASSERT_NE(mkdtemp(templ.data()), nullptr);
    dir_ = templ;
    path_ = (dir_ / "crush.db").string();
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }

  std::unique_ptr<Store> open_store() {
    Result<std::unique_ptr<Store>> store = Store::open(path_);
    EXPECT_TRUE(store.ok()) << (store.ok() ? "" : store.error().message);
    return store.ok() ? std::move(store).value() : nullptr;
  }

  std::filesystem::path dir_;
  std::string path_;
};

}  // namespace crush::storage
